#!/usr/bin/env bash
# phantom_sod.sh -- CPU reference: Phantom SPH (github danieljprice/phantom) on Sod's 3D shock tube,
# measured at t = 0.2 with warpsph's own L1 (warpsph/analysis/shock_tube.py), to set beside
# `warpsph compare` on scenes/shock_tube*.toml.
#
# What it runs
#   Phantom's own tube (SETUP=shock, src/setup/setup_shock.f90, case 1 "Sod"): rho 1 / 0.125,
#   P 1 / 0.1, v = 0, gamma = 1.4 (Phantom's default gamma there is 5/3: set here), interface at
#   x = 0, tube -0.5 < x < 0.5 NOT periodic along x (fixed boundary particles nint(2.01 radkern hfact)
#   spacings deep at either end, 6 quintic, 5 cubic; the x box padded by 1000 spacings),
#   periodic across y and z. Equal masses; close-packed lattices, nx x 24 x 24 on the left (x
#   spacing dx = 0.5/nx, rows 0.866 dx,
#   layers 0.816 dx), nx/2 x 12 x 12 on the right: N = 648 nx (82 944 at nx = 128); no smoothing
#   of the jump (smooth_fac = 0). Phantom's defaults otherwise: quintic kernel (the shock setup's
#   own) with hfact 1.0, or KERNEL=cubic with hfact 1.2; viscosity alpha from the Cullen & Dehnen
#   switch in [0, alphamax = 1], beta = 2 (not scaled by alpha), conductivity alphau = 1 with
#   v_u = sqrt(|dP|/rho_ab); global leapfrog steps, C_cour 0.3, C_force 0.25.
#   NB: Phantom's unit tube holds the whole of N, warpsph's 2-long periodic tube only half of its
#   N in |x| < 0.5: at the same N Phantom's left spacing (m/rho)^(1/3) is 1/287 (nx = 128) against
#   warpsph's 1/128; nx = 56 (N = 36 288) matches warpsph's spacing, and XHALF=1 with nx = 112
#   (N = 72 576) does so in a tube -1 < x < 1 as long as warpsph's (36 288 of them in |x| < 0.5),
#   which keeps the fixed end particles away from the shock (at nx = 56 the right-hand ones start
#   at x = 0.39, a kernel radius from the shock at 0.35). warpsph's scenes/shock_tube.toml (the same
#   hexagonal lattice) at n_left = 112 and 12 rows across has that tube's lattice, spacing and count
#   in |x| < 1 (tools/record_results.py --only shock_tube_3d_phantom_spacing.).
#
# What it prints
#   N, Phantom's energy error (relative change of etot in the .ev file), the t = 0.2 dump's path,
#   then L1 of rho, vx, P, u over |x| < 0.5 (mean over particles, exact solution from
#   warpsph.reference.ideal_riemann; rho = m (hfact/h)^3, P = (gamma - 1) rho u) over the gas
#   particles (the fixed boundary particles, whose outermost layers have truncated sums, left out)
#   and over all, L1(rho)'s share by region and the star state's bias either side of the contact,
#   as `warpsph compare` prints them for a warpsph tube (warpsph/analysis/shock_tube.py). Runs the
#   venv's python from the repo root (warpsph importable).
#
# Usage
#   tools/phantom_sod.sh [NX] [PHANTOM_DIR]      NX default 128 (N = 648 NX)
#   env: PHANTOM_DIR (a checkout of danieljprice/phantom, default /tmp/phantom_sod/phantom, measured
#        at f68ddd740; `git clone https://github.com/danieljprice/phantom`; needs gfortran),
#        KERNEL (quintic|cubic, default quintic), THREADS (OMP threads, default 1),
#        XHALF (the tube is -XHALF < x < XHALF, default 0.5; NX counts the left half's x spacings),
#        WORKDIR (default /tmp/phantom_sod/run_<kernel>_nx<NX>[_x<XHALF>]), PYTHON (default python).
#   Time on one thread of this 2-core CPU: nx = 128 quintic 6.8 min (324 steps), cubic 3.0 min
#   (257 steps); nx = 56 quintic 1.3 min; XHALF=1 nx = 112 quintic 2.7 min.
set -euo pipefail

NX=${1:-128}
PHANTOM_DIR=${2:-${PHANTOM_DIR:-/tmp/phantom_sod/phantom}}
KERNEL=${KERNEL:-quintic}
THREADS=${THREADS:-1}
XHALF=${XHALF:-0.5}
WORKDIR=${WORKDIR:-/tmp/phantom_sod/run_${KERNEL}_nx${NX}$([ "$XHALF" = 0.5 ] || echo "_x$XHALF")}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$WORKDIR"; cd "$WORKDIR"

# --- build (serial: Phantom's Makefile has no Fortran module dependencies). Rebuilt from clean
# when the kernel differs from the last build's; binaries copied per kernel.
MK="SETUP=shock SYSTEM=gfortran KERNEL=$KERNEL"
STAMP="$PHANTOM_DIR/build/.phantom_sod_kernel"
if [ "$(cat "$STAMP" 2>/dev/null)" != "$KERNEL" ]; then make -C "$PHANTOM_DIR" clean $MK > build.log 2>&1 || true; fi
make -C "$PHANTOM_DIR" $MK >> build.log 2>&1 || { tail -20 build.log; exit 1; }
make -C "$PHANTOM_DIR" setup $MK >> build.log 2>&1 || { tail -20 build.log; exit 1; }
echo "$KERNEL" > "$STAMP"
cp "$PHANTOM_DIR/bin/phantom" "$PHANTOM_DIR/bin/phantomsetup" .

# --- initial conditions: non-interactive phantomsetup from a .setup file (no shock.in yet, so
# hfact and the viscosity parameters take Phantom's defaults)
rm -f shock.in shock_0* shock01.*
cat > shock.setup <<EOF
use_radpulse_units = F
densleft = 1.000
densright = 0.125
prleft = 1.0
prright = 0.1
vxleft = 0.
vxright = 0.
vyleft = 0.
vyright = 0.
vzleft = 0.
vzright = 0.
xleft = -$XHALF
xright = $XHALF
xshock = 0.
nx = $NX
smooth_fac = 0.
gamma = 1.4
tmax = 0.2
dtmax = 0.2
ieos = 2
gmw = 2.381
EOF
./phantomsetup shock < /dev/null > setup.log 2>&1 || { tail -20 setup.log; exit 1; }
sed -i "s|^\( *iverbose =\) *[^ ]*|\1 -1|" shock.in

# --- run to t = 0.2 (one dump, shock_00001, at t = 0.2)
t0=$(date +%s)
OMP_NUM_THREADS=$THREADS ./phantom shock.in > run.log 2>&1 || { tail -20 run.log; exit 1; }
N=$(awk '/npart  *=/ {print $NF; exit}' setup.log)
echo "phantom_sod: kernel=$KERNEL nx=$NX tube -$XHALF..$XHALF N=$N threads=$THREADS wall=$(( $(date +%s) - t0 )) s" \
     "steps=$(awk '/Since code start/ {print $4; exit}' run.log) commit=$(git -C "$PHANTOM_DIR" rev-parse --short HEAD 2>/dev/null || echo ?)"
echo "  t = 0.2 dump: $WORKDIR/shock_00001"

# --- reader and measurement (Phantom's tagged Fortran dump: header of 8 typed tag/value blocks,
# then per block one record (n, nums(8)) and per array a tag record and a data record)
cd "$ROOT"
"${PYTHON:-python}" - "$WORKDIR/shock_00001" "$WORKDIR/shock01.ev" <<'EOF'
import sys
import numpy as np
from warpsph.analysis.shock_tube import l1_by_region, star_line, star_states
from warpsph.reference.ideal_riemann import l1_error, solve_ideal_riemann

DT = {1: "<i4", 2: "<i1", 3: "<i2", 4: "<i4", 5: "<i8", 6: "<f8", 7: "<f4", 8: "<f8"}

def read_dump(path):
    raw, rec, pos = open(path, "rb").read(), [], 0
    while pos < len(raw):
        n = int(np.frombuffer(raw, "<i4", 1, pos)[0]); rec.append(raw[pos + 4:pos + 4 + n]); pos += 8 + n
    k, hdr = 2, {}
    for t in range(1, 9):
        nv = int(np.frombuffer(rec[k], "<i4")[0]); k += 1
        if nv:
            for j, v in enumerate(np.frombuffer(rec[k + 1], DT[t])):
                hdr.setdefault(rec[k][16 * j:16 * j + 16].decode().strip(), []).append(v)
            k += 2
    nb = int(np.frombuffer(rec[k], "<i4")[0]); k += 1
    blocks = [(int(np.frombuffer(rec[k + i], "<i8", 1)[0]), np.frombuffer(rec[k + i], "<i4", 8, 8)) for i in range(nb)]
    k += nb; arr = {}
    for n, nums in blocks:
        for t in range(1, 9):
            for _ in range(nums[t - 1]):
                arr.setdefault(rec[k].decode().strip(), np.frombuffer(rec[k + 1], DT[t])[:n]); k += 2
    return hdr, arr

dump, ev = sys.argv[1:3]
e = np.loadtxt(ev)[:, 5]                                   # .ev column 6: etot
print(f"  energy: etot relative change {(e[-1] - e[0]) / e[0]:+.2e} (largest {np.abs(e - e[0]).max() / e[0]:.2e})")
hdr, a = read_dump(dump)
t, gamma, hfact = (float(hdr[k][0]) for k in ("time", "gamma", "hfact"))
itype = a["itype"].astype(int) if "itype" in a else np.ones(len(a["x"]), int)
m = np.array(hdr["massoftype"], float)[itype - 1]
x, vx, u = a["x"], a["vx"], a["u"]
rho = m * (hfact / np.abs(a["h"])) ** 3
p = (gamma - 1.0) * rho * u
sol = solve_ideal_riemann(1.0, 0.0, 1.0, 0.125, 0.0, 0.1, gamma=gamma)
gas, inside = itype == 1, np.abs(x) < 0.5
print(f"  t = {t:.4g}, gamma = {gamma:.4g}, hfact = {hfact:.3g}, {gas.sum()} gas + {(~gas).sum()} boundary particles, "
      f"box y {a['y'].min():.4f}..{a['y'].max():.4f}, z {a['z'].min():.4f}..{a['z'].max():.4f}")
for label, s in (("gas", inside & gas), ("all", inside)):
    l1 = [l1_error(sol, x[s], v[s], t, q) for q, v in (("rho", rho), ("u", vx), ("p", p), ("e", u))]
    print(f"  L1 over |x| < 0.5 ({label}, {s.sum()}): density {l1[0]:.3e}, velocity {l1[1]:.3e}, "
          f"pressure {l1[2]:.3e}, u {l1[3]:.3e}")
print("  L1(rho) by region (gas): share of the whole [region's own mean] particles")
for name, share, mean, count in l1_by_region(x[gas], rho[gas], t, sol):
    print(f"    {name:22s} {share:.3e} [{mean:.3e}] {count}")
for side, bias in star_states(x[gas], rho[gas], p[gas], t, sol).items():
    print(star_line(bias, side))
EOF
