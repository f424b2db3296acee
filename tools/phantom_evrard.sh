#!/usr/bin/env bash
# phantom_evrard.sh -- CPU reference benchmark: Phantom SPH (github danieljprice/phantom)
# on the Evrard collapse, reported as particle-steps per second for comparison with our code.
#
# What it measures
#   Wall time of NSTEPS (default 10) global timesteps of Phantom's own Evrard setup
#   (SETUP=evrard: M=R=G=1, u=0.05 GM/R, gamma=5/3, cubic spline, hfact=1.2,
#   self-gravity by tree with tree_accuracy=0.5, Phantom's default viscosity switches).
#   Phantom is built with IND_TIMESTEPS=no (also the evrard default), so every step
#   moves all N particles:  particle_steps_per_s = N * steps / wall_s.
#   wall_s is Phantom's own "Wall time since last summary": the sum of the step()
#   timer over the evolve loop. It EXCLUDES setup, reading the dump, the initial force
#   computation done at startup, .ev writes and dump writes. It INCLUDES tree builds,
#   density and force (hydro + gravity) and the occasional extra force evaluation that
#   Phantom's leapfrog does when its velocity-dependent-force check (tolv) fails.
#   The total process wall time is printed as well, for reference only.
#
# Usage
#   tools/phantom_evrard.sh {small|large|10659|39293} [PHANTOM_DIR]
#     small = 10659 particles, large = 39293 (Phantom iterates to exactly the requested np)
#   env: PHANTOM_DIR (default /tmp/phantom/src), THREADS (OMP threads, default 1),
#        NSTEPS (default 10), WORKDIR (scratch dir, default a new /tmp/phantom/evrard_run.*),
#        NEIGH=0 to skip the extra untimed nmax=0 run that reports the mean neighbour number.
set -euo pipefail

case "${1:-}" in
  small|10659) NP=10659 ;;
  large|39293) NP=39293 ;;
  *) echo "usage: $0 {small|large|10659|39293} [PHANTOM_DIR]" >&2; exit 2 ;;
esac
PHANTOM_DIR=${2:-${PHANTOM_DIR:-/tmp/phantom/src}}
THREADS=${THREADS:-1}
NSTEPS=${NSTEPS:-10}
WORKDIR=${WORKDIR:-$(mkdir -p /tmp/phantom && mktemp -d /tmp/phantom/evrard_run.XXXXXX)}
mkdir -p "$WORKDIR"; cd "$WORKDIR"

# --- build (make is a cheap no-op when already built with these options).
# Serial on purpose: Phantom's build/Makefile has no Fortran module dependencies, so -j fails.
MK="SETUP=evrard SYSTEM=gfortran IND_TIMESTEPS=no"
make -C "$PHANTOM_DIR" $MK > build.log 2>&1 || { tail -20 build.log; exit 1; }
make -C "$PHANTOM_DIR" setup $MK >> build.log 2>&1 || { tail -20 build.log; exit 1; }
BIN="$PHANTOM_DIR/bin"

# --- initial conditions: non-interactive phantomsetup driven by a .setup file
cat > evrard.setup <<EOF
# units (code units then have G=1; M = R = 1 below)
           mass_unit =      solarm
           dist_unit =      solarr
# body 1: Evrard collapse
           iprofile1 =           7    ! 7 = Evrard collapse
              Rstar1 =    1.0 rsun
              Mstar1 =    1.0 msun
            ui_coef1 =       0.050    ! u in units of GM/R
                 np1 =       $NP
# equation of state
                ieos =           2
               gamma =  1.66666667
                  mu =      0.5988
# no relaxation
               relax =           F
            tol_ekin =   1.000E-07
              maxits =        1000
   write_rho_to_file =           F
EOF
"$BIN/phantomsetup" evrard < /dev/null > setup.log 2>&1 || { tail -20 setup.log; exit 1; }

# --- run options: stop after NSTEPS steps; dtmax = tmax so no dump falls inside the run
setopt() { sed -i "s|^\( *$1 =\) *[^ ]*|\1 $2|" "$3"; }
setopt nmax "$NSTEPS" evrard.in
setopt dtmax 3.0 evrard.in
setopt iverbose 0 evrard.in

# --- optional untimed run: nmax=0 (initial derivs only) with iverbose=2 for neighbour stats
NEIGHMEAN=skipped
if [ "${NEIGH:-1}" != 0 ]; then
  mkdir -p nb && cp evrard.in evrard_00000.tmp nb/
  (cd nb && setopt nmax 0 evrard.in && setopt iverbose 2 evrard.in &&
   OMP_NUM_THREADS=$THREADS "$BIN/phantom" evrard.in > nb.log 2>&1) || true
  NEIGHMEAN=$(sed -n 's/.*real neigh mean = *\([0-9.]*\).*/\1/p' nb/nb.log | head -1)
fi

# --- timed run
t0=$(date +%s.%N)
OMP_NUM_THREADS=$THREADS "$BIN/phantom" evrard.in > run.log 2>&1 || { tail -20 run.log; exit 1; }
t1=$(date +%s.%N)

# --- parse Phantom's own summary (summed in case more than one summary was printed)
N=$(awk '/npart total/ {print $NF; exit}' run.log)
STEPS=$(awk '/Number of steps since last summary/ {for(i=1;i<=NF;i++) if ($i~/^[0-9]+$/) s+=$i} END{print s+0}' run.log)
WALL=$(awk '/Wall time since last summary/ {for(i=1;i<=NF;i++) if ($i~/^[0-9.]+$/) {
         f=($(i+1)~/hour/)?3600:($(i+1)~/minute/)?60:1; w+=$i*f}} END{printf "%.3f", w}' run.log)
EXTRA=$(awk '/^\|times/ {getline; print $2; exit}' run.log)   # steps with an extra force call
awk -v n="$N" -v s="$STEPS" -v w="$WALL" -v th="$THREADS" -v t0="$t0" -v t1="$t1" \
    -v nb="$NEIGHMEAN" -v ex="${EXTRA:-0}" -v dir="$WORKDIR" 'BEGIN {
  printf "phantom_evrard: N=%d threads=%d steps=%d wall_s=%.3f particle_steps_per_s=%.4g\n", n, th, s, w, n*s/w
  printf "  (mean neighbours incl. self=%s, steps with extra tolv force call=%s, process wall incl. startup=%.2f s, dir=%s)\n", nb, ex, t1-t0, dir }'
