#!/bin/sh
# bench/liggghts-triaxial.sh - tcrig's triaxial test cross-checked against LIGGGHTS, an
# established DEM code (Debian's liggghts package): tcrig runs its test and writes each
# consolidated sample (`tcrig twin --triaxial --json --export-sample DIR`), LIGGGHTS runs the
# same test on the same sample with the same contact law and micro-parameters
# (bench/liggghts_triaxial.py, bench/liggghts-triaxial.in), and the two deviator–axial strain
# curves are compared up to tcrig's peak: the largest and rms difference at matched strains (of
# the peak), the peaks, the elastic-stage slopes, E50. Figures only, no pass or fail; the
# cross-check's own test is tests/integration/test_liggghts_crosscheck.py.
#
#   bench/liggghts-triaxial.sh [KPA ...]   default 68.9; "all": 27.6 68.9 103.4
#   TCRIG=build/tcrig  TWIN_ARGS="--size-cut 13.2"  WORK=/tmp/dir  (kept if given)
#
# docs/twin-triaxial.md, "Cross-check against LIGGGHTS", says what is the same, what differs and
# what the figures are on the shipped packing.
set -eu

here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
tcrig=${TCRIG:-$root/build/tcrig}

if ! command -v liggghts >/dev/null 2>&1; then
	echo "liggghts-triaxial: liggghts is not on PATH (Debian: apt-get install liggghts)" >&2
	exit 2
fi
if [ ! -x "$tcrig" ]; then
	echo "liggghts-triaxial: no tcrig at $tcrig (make build/tcrig, or TCRIG=...)" >&2
	exit 2
fi

if [ $# -eq 0 ]; then
	set -- 68.9
elif [ "$1" = all ]; then
	set -- 27.6 68.9 103.4
fi

if [ -n "${WORK:-}" ]; then
	work=$WORK
	mkdir -p "$work"
else
	work=$(mktemp -d)
	trap 'rm -rf "$work"' EXIT
fi

# the plain linear law, which the LIGGGHTS input models: the shipped twin.conf without its dem
# calibrated block, the rolling resistance and the bonds at 0 (the contact modulus the dem
# block's)
sed -e '/^  # --- dem calibrated (written/,/^  # --- end dem calibrated ---/{//!d}' \
	-e 's/rolling_friction = [0-9.]*;/rolling_friction = 0.0;/' \
	-e 's/bond_tensile_kPa = [0-9.]*;/bond_tensile_kPa = 0.0;/' \
	-e 's/bond_shear_kPa = [0-9.]*;/bond_shear_kPa = 0.0;/' \
	"$root/config/twin.conf" >"$work/plain.conf"
echo "tcrig: triaxial test of the plain law, the samples exported to $work/samples"
t0=$(date +%s)
# shellcheck disable=SC2086
"$tcrig" twin --rig "$root/config/rig.conf" -c "$work/plain.conf" --triaxial --json --quiet \
	${TWIN_ARGS:-} --export-sample "$work/samples" >"$work/tcrig.json"
echo "tcrig: $(($(date +%s) - t0)) s for the three tests"

for kpa in "$@"; do
	sample="$work/samples/sample-${kpa}kPa.json"
	if [ ! -f "$sample" ]; then
		echo "liggghts-triaxial: no sample at $kpa kPa (27.6, 68.9, 103.4)" >&2
		exit 2
	fi
	/usr/bin/python3 "$here/liggghts_triaxial.py" --sample "$sample" --tcrig "$work/tcrig.json" \
		--work "$work/liggghts-$kpa"
done
