#!/bin/sh
# twin-restraint.sh - what restrains the composite beam: the runs behind docs/twin.md's "What it shows"
# (the mechanisms measured, and the three gravel models side by side). Prints figures, never
# fails on them. Long: the DEM and mc runs take about a minute each; `all` is ~40 runs.
#   bench/twin-restraint.sh mechanisms   SMA13 at -20 °C (and 0 °C): candidates (a)-(f), each
#                                        on RIG.md's gravel (280 MPa, isotropic) unless it says
#                                        otherwise
#   bench/twin-restraint.sh table        every mixture, interval and gravel model
set -eu
cd "$(dirname "$0")/.."
what=${1:-all}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
T=./build/tcrig

# one line of figures from tcrig twin --json
row() {
	label=$1
	shift
	$T twin --json "$@" 2>/dev/null | /usr/bin/python3 -c '
import json, sys
d = json.load(sys.stdin); a = d["alpha"]
print("%-44s %s %5.0f  free %5.2f %5.2f  composite %5.2f %5.2f  R %6.3f  (%.0f s)" % (
    sys.argv[1], d["mixture"], d["final_C"], a["free-1/5"], a["free-3/5"],
    a["composite-1/5"], a["composite-3/5"], d["R"], d["wall_s"]))' "$label"
}

# a copy of the configuration with one material or twin.conf line changed
variant() {
	dir=$tmp/$1
	file=$2
	expr=$3
	mkdir -p "$dir"
	cp -r config/* "$dir/"
	sed -i "$expr" "$dir/$file"
	echo "$dir/rig.conf"
}

if [ "$what" = mechanisms ] || [ "$what" = all ]; then
	# RIG.md's continuum gravel, not the calibrated one (twin.conf's calibrated block)
	rigg="--set gravel.E_MPa=280 --set gravel.Ev_ratio=1"
	iso="--set gravel.Ev_ratio=1"
	echo "== the shipped model (the calibrated gravel) and RIG.md's gravel"
	for g in linear mc dem; do
		row "$g, calibrated gravel" --gravel $g --final -20
		row "$g, RIG.md's gravel" --gravel $g --final -20 $rigg
	done
	echo "== (a) the asphalt's effective modulus (the beam's E; RIG.md: 7500 MPa at -10 °C)"
	for e in 4000 2500 2000 1500; do
		rig=$(variant "E$e" materials/SMA13.conf "s/E_MPa = 7500.0/E_MPa = $e.0/")
		for f in 0 -20; do
			row "linear, no crust, E $e MPa" --rig "$rig" --gravel linear --final $f \
				--set interlayer.penetration_mm=0 $rigg
		done
	done
	rig=$(variant E2000 materials/SMA13.conf "s/E_MPa = 7500.0/E_MPa = 2000.0/")
	row "dem, E 2000 MPa" --rig "$rig" --final -20 --set interlayer.penetration_mm=0 $rigg
	row "mc, E 2000 MPa" --rig "$rig" --gravel mc --final -20 --set interlayer.penetration_mm=0 $rigg
	row "mc, E 2000 MPa, crust 10 mm at 550 MPa" --rig "$rig" --gravel mc --final -20 \
		--set interlayer.penetration_mm=10 --set interlayer.crust_modulus_MPa=550 $rigg
	echo "== (b) the bound crust: penetration and modulus"
	for p in 5 10; do
		for m in 550 2000; do
			row "linear, crust $p mm at $m MPa" --gravel linear --final -20 \
				--set interlayer.penetration_mm=$p --set interlayer.crust_modulus_MPa=$m $rigg
		done
	done
	row "mc, crust 5 mm at 550 MPa" --gravel mc --final -20 \
		--set interlayer.penetration_mm=5 --set interlayer.crust_modulus_MPa=550 $rigg
	row "dem, crust 10 mm at 550 MPa" --final -20 \
		--set interlayer.penetration_mm=10 --set interlayer.crust_modulus_MPa=550 $rigg
	echo "== (c) locked-in compaction stresses (the packing compacted harder, top free)"
	for c in 1000 5000; do
		rig=$(variant "C$c" twin.conf "s/compaction_kPa = 100.0;/compaction_kPa = $c.0;/")
		row "dem, compacted at $c kPa" --rig "$rig" --cache "$tmp/cache" --final -20 \
			--set interlayer.penetration_mm=0 $rigg
	done
	echo "== (d) the mould's wall friction"
	row "dem, wall friction 2.0" --final -20 --cache "$tmp/cache" --set mould.wall_friction=2 \
		--set interlayer.penetration_mm=0 $rigg
	echo "== (e) the isotropic continuum gravel's modulus (1134: the calibration of E alone)"
	for e in 560 840 1134 1400; do
		for f in 0 -20; do
			row "linear, gravel E $e MPa" --gravel linear --final $f --set gravel.E_MPa=$e $iso
		done
	done
	row "mc, gravel E 1134 MPa" --gravel mc --final -20 --set gravel.E_MPa=1134
	for nu in 0.25 0.45; do
		row "linear, gravel E 1134 MPa, nu $nu" --gravel linear --final 0 \
			--set gravel.E_MPa=1134 --set gravel.nu=$nu $iso
	done
	echo "== (f) the gravel's cross-anisotropy E_v/E_h at the calibrated E_h (twin.conf)"
	for r in 1 2 3.88777 6; do
		for f in 0 -10 -20; do
			row "linear, gravel E_v/E_h $r" --gravel linear --final $f --set gravel.Ev_ratio=$r
		done
	done
fi

if [ "$what" = table ] || [ "$what" = all ]; then
	echo "== the three gravel models, every mixture and interval (the shipped configuration)"
	for m in SMA13 AC16 AC20; do
		for f in 0 -10 -20; do
			for g in linear mc dem; do
				row "$g" --mixture $m --final $f --gravel $g
			done
		done
	done
fi
