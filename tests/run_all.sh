#!/bin/sh
# ./leuko test, inside the environment: the suite in serial (its tests shared out to two
# pytest processes; those of a module fixture kept together), the parallel tests on 2 MPI ranks
# (python3 -m mpi4py makes one failing rank abort all), then every demo in its fast mode,
# in serial and on 2 MPI ranks.
# Extra arguments go to pytest (e.g. ./leuko test -k shell).
set -u
cd "$LEUKO_REPO"
status=0
failed=""

echo "== serial test suite (shared out to two pytest processes, if pytest-xdist is there)"
xdist=""
python3 -c "import xdist" 2>/dev/null && xdist="-n 2 --dist loadgroup"
# shellcheck disable=SC2086
python3 -m pytest -p no:cacheprovider --color=no $xdist "$@" || { status=1; failed="$failed serial"; }

echo "== parallel tests on 2 MPI ranks (rank 1 logs to /tmp/leuko-pytest-rank1.log)"
mpirun -n 2 python3 -m mpi4py -m pytest -p no:cacheprovider --color=no -m "parallel and not launcher" "$@" ||
    { status=1; failed="$failed parallel"; cat /tmp/leuko-pytest-rank1.log 2>/dev/null; }

echo "== demos (fast mode), two at a time"
# each demo's output is kept in its folder's demo.log and shown when it has finished
demo_serial() {
    name=$(basename "$1" .py)
    mkdir -p "/tmp/leuko-demos/$name"
    python3 "$1" --fast --out "/tmp/leuko-demos/$name" > "/tmp/leuko-demos/$name/demo.log" 2>&1
}
demo_report() {  # demo, exit status
    echo "-- $1"
    cat "/tmp/leuko-demos/$(basename "$1" .py)/demo.log"
    if [ "$2" -eq 0 ]; then
        echo "demo passed: $1"
    else
        status=1
        failed="$failed $1"
    fi
}
set -- demos/*.py
while [ $# -gt 0 ]; do
    [ -e "$1" ] || { shift; continue; }
    a=$1; shift
    demo_serial "$a" & pa=$!
    b=""
    if [ $# -gt 0 ]; then
        b=$1; shift
        demo_serial "$b" & pb=$!
    fi
    wait $pa; ra=$?
    demo_report "$a" $ra
    if [ -n "$b" ]; then
        wait $pb; rb=$?
        demo_report "$b" $rb
    fi
done

echo "== demos on 2 MPI ranks (fast mode)"
for demo in demos/*.py; do
    [ -e "$demo" ] || continue
    echo "-- $demo (2 ranks)"
    if mpirun -n 2 python3 -m mpi4py "$demo" --fast --out "/tmp/leuko-demos/np2/$(basename "$demo" .py)"; then
        echo "demo passed on 2 ranks: $demo"
    else
        status=1
        failed="$failed $demo(2 ranks)"
    fi
done
[ $status -eq 0 ] && echo "== all passed" || echo "== FAILED:$failed"
exit $status
