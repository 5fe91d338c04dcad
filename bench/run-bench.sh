#!/bin/sh
# run-bench.sh - whole-command benchmarks: prints figures, never fails on time.
set -eu
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# the spine's figures are of the run itself: the simple truth model and the simple predictor
# alongside (the shipped default is the FDM-DEM twin for both, measured below)
mkdir -p "$tmp/cfg"
cp -r config/program config/materials config/twin.conf "$tmp/cfg/"
sed -e 's|truth = "twin";|truth = "simple";|' -e 's|model = "twin";|model = "simple";|' \
	config/rig.conf >"$tmp/cfg/rig.conf"

# best of n wall times of a command, in seconds
best_of() {
	n=$1
	shift
	best=""
	i=0
	while [ $i -lt "$n" ]; do
		s=$(date +%s.%N)
		"$@" >/dev/null
		e=$(date +%s.%N)
		best=$(awk -v s="$s" -v e="$e" -v b="$best" 'BEGIN { w = e - s; if (b == "" || w < b) b = w; printf "%.3f", b }')
		i=$((i + 1))
	done
	echo "$best"
}

w=$(best_of 3 ./build/tcrig run --sim --speed max --final -20 --quiet --no-twin -o "$tmp/s.h5" --force -c "$tmp/cfg/rig.conf")
echo "run: 9-hour -20 °C simulated test at 1 Hz, --speed max, simple truth, no twin: $w s (best of 3)"

# the twin's own end-of-run line goes to stderr
quiet() { "$@" 2>/dev/null; }
w=$(best_of 3 quiet ./build/tcrig run --sim --speed max --final -20 --quiet -o "$tmp/s.h5" --force -c "$tmp/cfg/rig.conf")
echo "run: the same with the twin alongside (simple predictor), flags on: $w s (best of 3)"
w=$(best_of 3 quiet ./build/tcrig report "$tmp/s.h5" -o "$tmp/r.html" --force)
echo "report: a 9-hour session to one self-contained HTML file: $w s (best of 3), $(wc -c <"$tmp/r.html") bytes"
# the bus path end to end: tcrig bridge on a pseudo-terminal into tcrig run over slcan
sed -e 's|source = "sim";|source = "slcan";|' -e "s|tty = \"/dev/ttyACM0\";|tty = \"$tmp/tty\";|" \
	"$tmp/cfg/rig.conf" >"$tmp/rig-slcan.conf"
cp -r config/program config/materials "$tmp/"
s=$(date +%s.%N)
./build/tcrig bridge -c "$tmp/rig-slcan.conf" --sim --speed max --slcan "$tmp/tty" --pty --quiet &
bridge=$!
i=0
while [ ! -e "$tmp/tty" ] && [ $i -lt 200 ]; do sleep 0.01; i=$((i + 1)); done
./build/tcrig run -c "$tmp/rig-slcan.conf" --speed max --quiet -o "$tmp/bus.h5" >/dev/null
wait $bridge
e=$(date +%s.%N)
awk -v s="$s" -v e="$e" 'BEGIN { printf "bus: 9-hour -20 °C test, tcrig bridge --speed max over a pty into tcrig run over slcan: %.2f s\n", e - s }'

# ---- recorded sessions replayed (docs/regression.md) ----------------------------------
n=$(ls replay/sessions/*.h5 | wc -l)
w=$(best_of 3 ./build/tcrig replay --check replay/sessions/*.h5)
kib=$(cat replay/sessions/*.h5 | wc -c)
kje=$(cat replay/sessions/*.expected.json | wc -c)
echo "regress: the whole regression suite ($n sessions, $((kib / 1024)) KiB + $((kje / 1024)) KiB of expected results) replayed and checked: $w s (best of 3)"
w=$(best_of 3 quiet ./build/tcrig replay "$tmp/s.h5" --fast --quiet -o "$tmp/s-replay.h5" --force)
echo "replay: a 9-hour session at 1 Hz (32 401 scans) again through balance, α/R, the twin and the flags: $w s (best of 3)"
# a full-rate bus session with its frames, replayed through the decoder
./build/tcrig bridge -c "$tmp/rig-slcan.conf" --sim --speed max --slcan "$tmp/tty" --pty --quiet &
bridge=$!
i=0
while [ ! -e "$tmp/tty" ] && [ $i -lt 200 ]; do sleep 0.01; i=$((i + 1)); done
quiet ./build/tcrig run -c "$tmp/rig-slcan.conf" --speed max --quiet --raw -o "$tmp/bus-raw.h5" >/dev/null
wait $bridge
w=$(best_of 3 quiet ./build/tcrig replay "$tmp/bus-raw.h5" --fast --quiet -o "$tmp/bus-replay.h5" --force)
echo "replay: a 9-hour bus session at 1 Hz, its $(/usr/bin/python3 -c "import h5py,sys; print(len(h5py.File(sys.argv[1],'r')['raw/time']))" "$tmp/bus-raw.h5") frames again through the decoder and the pipeline: $w s (best of 3)"
# ---- the twin (issue 5): the whole 9-hour -20 °C program, per gravel model ----------------------
echo "twin: the machine: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg) (it may be shared)"
for g in linear mc dem; do
	o=$(./build/tcrig twin --gravel "$g" --json 2>/dev/null)
	echo "twin: 9-hour -20 °C program, gravel $g: $(echo "$o" | /usr/bin/python3 -c 'import json,sys; o=json.load(sys.stdin); print("%.2f s wall, R %.3f, %d particles" % (o["wall_s"], o["R"], o["particles"]))')"
done
# the DEM on the held mould with 200 updates a step, which meet 1e-5 at every step
# (docs/twin-dem.md, the coupled solve and its convergence); the shipped cap is 40
sed -e 's/dem_walls = "friction";/dem_walls = "held";/' \
	-e 's/dem_max_iterations = 40;/dem_max_iterations = 200;/' config/twin.conf >"$tmp/held.conf"
o=$(./build/tcrig twin -c "$tmp/held.conf" --rig config/rig.conf --gravel dem --json 2>/dev/null)
echo "twin: 9-hour -20 °C program, gravel dem on the held mould, 200 updates a step: $(echo "$o" | /usr/bin/python3 -c 'import json,sys; o=json.load(sys.stdin); s=o["solve"]; print("%.2f s wall, R %.3f, %d of %d steps above %g, %.1f updates a step" % (o["wall_s"], o["R"], s["unconverged"], s["steps"], s["tolerance"], s["mean_iterations"]))')"
w=$(best_of 1 quiet ./build/tcrig run --sim --speed max --final -20 --quiet -o "$tmp/t.h5" -c config/rig.conf)
echo "run: 9-hour -20 °C simulated test, the shipped default (make run): the gauges sample the twin and the twin alongside is the twin (DEM gravel): $w s"
# the triaxial check of the DEM gravel (docs/twin-triaxial.md): three tests on the shipped packing
o=$(./build/tcrig twin --triaxial --json --quiet)
echo "twin: triaxial test of the DEM gravel, the shipped packing: $(echo "$o" | /usr/bin/python3 -c 'import json,sys; o=json.load(sys.stdin); print("%.1f s wall (%s), %.1f s CPU, %d particles a sample, largest inertial number %.1e" % (o["wall_s"], ", ".join("%.1f" % t["wall_s"] for t in o["tests"]), sum(t["cpu_s"] for t in o["tests"]), o["particles"], o["quasi_static"]["inertial_max"]))')"
sed -e 's/^  threads = 2;/  threads = 1;/' config/twin.conf >"$tmp/triax-seq.conf"
o=$(./build/tcrig twin --triaxial --json --quiet -c "$tmp/triax-seq.conf")
echo "twin: triaxial test, the same three one after the other (threads = 1): $(echo "$o" | /usr/bin/python3 -c 'import json,sys; o=json.load(sys.stdin); print("%.1f s wall, %.1f s CPU (consolidation + shear of each, wall: %s)" % (o["wall_s"], sum(t["cpu_s"] for t in o["tests"]), ", ".join("%.1f + %.1f" % (t["consolidate_s"], t["shear_s"]) for t in o["tests"])))')"
# the DEM's calibration on the triaxial test (docs/twin-triaxial.md), on the 13.2 mm cut, from
# the dem block's starts (the shipped dem calibrated block emptied): the three parameters to the
# lab's three figures (the consolidation made again whenever the contact modulus moves), then the
# bonds alone to a cohesion of 45 kPa (the consolidation kept: the bonds come on at the shear)
for fit in shipped bonds; do
	mkdir -p "$tmp/cal-$fit"
	cp -r config/program config/materials config/rig.conf "$tmp/cal-$fit/"
	sed -e 's/size_cut_mm = 9.5;/size_cut_mm = 13.2;/' \
		-e '/^  # --- dem calibrated (written/,/^  # --- end dem calibrated ---/{//!d}' \
		config/twin.conf >"$tmp/cal-$fit/twin.conf"
	if [ $fit = bonds ]; then
		sed -i -e 's/"dem.contact_modulus_MPa", "dem.rolling_friction", "dem.bond_strength_kPa"/"dem.bond_strength_kPa"/' \
			-e 's/targets = \["E_MPa", "friction_deg", "cohesion_kPa"\];/targets = ["cohesion_kPa"];/' \
			-e 's/rolling_friction = [0-9.]*;/rolling_friction = 0.0;/' \
			-e 's/bond_tensile_kPa = [0-9.]*;/bond_tensile_kPa = 250.0;/' \
			-e 's/bond_shear_kPa = [0-9.]*;/bond_shear_kPa = 250.0;/' "$tmp/cal-$fit/twin.conf"
		sed -i 's/cohesion_kPa = 69.1;/cohesion_kPa = 45.0;/' "$tmp/cal-$fit/materials/gravel.conf"
	fi
	o=$(./build/tcrig twin --rig "$tmp/cal-$fit/rig.conf" --calibrate-dem --json --quiet || true)
	echo "twin: --calibrate-dem, 13.2 mm cut, $fit: $(echo "$o" | /usr/bin/python3 -c 'import json,sys; o=json.load(sys.stdin); ev=o["evaluation"]; print("%.1f s wall, %d triaxial runs (%.1f s wall, %.1f s CPU each; %d with the consolidation kept, %.1f s CPU each), %s" % (o["wall_s"], o["evaluations"], sum(e["wall_s"] for e in ev) / len(ev), sum(e["cpu_s"] for e in ev) / len(ev), sum(e["consolidation_reused"] for e in ev), sum(e["cpu_s"] for e in ev if e["consolidation_reused"]) / max(1, sum(e["consolidation_reused"] for e in ev)), "met" if o["met"] else "NOT met"))')"
done

# ---- the diagnosis (issue 7): a 9-hour session at 1 Hz with relaxation hidden, all candidates ---
sed -e 's/gravel_model = "dem";/gravel_model = "linear";/' config/twin.conf >"$tmp/lin.conf"
sed -e 's/^  zone_mm = 5.0;/  zone_mm = 12.5;/' -e 's/thermal_dt_s = 30.0;/thermal_dt_s = 120.0;/' \
	"$tmp/lin.conf" >"$tmp/quick.conf"
cp config/twin.conf "$tmp/dem.conf"   # the shipped default: the DEM twin (issue 22: target 2 minutes)
for tw in quick lin dem; do
	sed 's/enabled = \["alpha_T"\];/enabled = ["alpha_T", "relaxation"]; relaxation = { g = 0.4; log10_tau_s = 3.3; };/' \
		"$tmp/$tw.conf" >"$tmp/$tw-hidden.conf"
	quiet ./build/tcrig run --sim --speed max --truth "$tmp/$tw-hidden.conf" --no-twin --quiet \
		-o "$tmp/d-$tw.h5" -c config/rig.conf >/dev/null
	o=$(./build/tcrig diagnose "$tmp/d-$tw.h5" -c "$tmp/$tw.conf" --json --quiet)
	echo "$o" | /usr/bin/python3 -c 'import json,sys
d=json.load(sys.stdin); tw=sys.argv[1]
what={"quick":"the quick twin (linear gravel, 12.5 mm zones, 120 s heat steps)","lin":"the twin at its default resolution (5 mm zones, the composite 10 x 10 x 5 mm), linear gravel, sensitivities at 12.5 mm","dem":"the shipped default twin (DEM gravel), its session made by itself"}[tw]
print("diagnose: 9-hour session at 1 Hz, all %d candidates, %s: %.1f s wall, %d twin runs (%d for sensitivities), missing %s" % (len(d["candidates"]), what, d["wall_s"], d["twin_runs"], d["twin_runs_fd"], ",".join(d["missing"]) or "none"))' "$tw"
done
