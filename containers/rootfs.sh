#!/bin/sh
# The dolfinx_leuko environment on a host without Docker: a Debian trixie root filesystem
# built by mmdebstrap from containers/packages.txt into a cache folder outside the repository.
#
#   sh containers/rootfs.sh packages   the package list, one a line
#   sh containers/rootfs.sh key        the cache key (hash of the list and of this builder)
#   sh containers/rootfs.sh path       where the environment lives (built or not)
#   sh containers/rootfs.sh ensure     build it unless it is there (what ./leuko does)
#   sh containers/rootfs.sh rebuild    build it anew
#
# Environment variables:
#   LEUKO_CACHE        cache folder (default /var/cache/dolfinx_leuko)
#   LEUKO_MIRROR       Debian mirror (default: the one the host's apt sources use)
#   LEUKO_MIN_FREE_KB  free space needed to build, in KiB (default 5 GB)
#   LEUKO_MMDEBSTRAP   the mmdebstrap command (default mmdebstrap)
#
# The build goes into a temporary folder that is renamed only when complete, under a lock, so
# two concurrent calls do not collide and a killed build never looks finished.
set -eu

LEUKO_BUILDER_VERSION=1
_here=$(CDPATH='' cd -- "$(dirname -- "$0")" && pwd)
LEUKO_PACKAGES_FILE=${LEUKO_PACKAGES_FILE:-$_here/packages.txt}
LEUKO_CACHE=${LEUKO_CACHE:-/var/cache/dolfinx_leuko}
LEUKO_MIN_FREE_KB=${LEUKO_MIN_FREE_KB:-5000000}
LEUKO_MMDEBSTRAP=${LEUKO_MMDEBSTRAP:-mmdebstrap}

die() {
    echo "leuko: $*" >&2
    exit 1
}

say() {
    echo "leuko: $*" >&2
}

leuko_packages() {
    # The list without comments and blank lines: the same expression as in the Dockerfile.
    sed -e 's/#.*//' -e 's/[[:space:]]//g' -e '/^$/d' "$LEUKO_PACKAGES_FILE"
}

leuko_key() {
    { leuko_packages; echo "builder=$LEUKO_BUILDER_VERSION"; } | sha256sum | cut -c1-16
}

leuko_root() {
    echo "$LEUKO_CACHE/rootfs-$(leuko_key)"
}

leuko_mirror() {
    if [ -n "${LEUKO_MIRROR:-}" ]; then
        echo "$LEUKO_MIRROR"
        return
    fi
    # The first Debian archive named in the host's apt sources (deb822 or one-line format).
    _m=$(cat /etc/apt/sources.list.d/*.sources /etc/apt/sources.list 2>/dev/null |
        sed -n -e 's/^URIs:[[:space:]]*\([^[:space:]]*\/debian\/\{0,1\}\)[[:space:]]*$/\1/p' \
            -e 's/^deb[[:space:]]\{1,\}\(\[[^]]*\][[:space:]]\{1,\}\)\{0,1\}\([^[:space:]]*\/debian\/\{0,1\}\)[[:space:]].*/\2/p' |
        head -n 1)
    [ -n "$_m" ] || die "no Debian mirror found in /etc/apt/sources*: set LEUKO_MIRROR"
    echo "$_m"
}

leuko_check_root() {
    [ "$(id -u)" = 0 ] || die "the environment needs root (unshare and chroot): run as root, or use containers/Dockerfile"
}

leuko_check_space() {
    _avail=$(df -Pk "$LEUKO_CACHE" | awk 'NR == 2 {print $4}')
    [ "$_avail" -ge "$LEUKO_MIN_FREE_KB" ] ||
        die "only $((_avail / 1000)) MB free in $LEUKO_CACHE; building the environment needs $((LEUKO_MIN_FREE_KB / 1000)) MB (set LEUKO_CACHE to a larger disk)"
}

leuko_check_network() {
    _mirror=$1
    _url="${_mirror%/}/dists/trixie/Release"
    _msg="cannot reach the Debian mirror $_mirror (no network?): it is needed once, to build the environment"
    if command -v curl >/dev/null 2>&1; then
        curl -fsS --max-time 20 -o /dev/null "$_url" 2>/dev/null || die "$_msg"
    elif command -v wget >/dev/null 2>&1; then
        wget -q -T 20 -O /dev/null "$_url" 2>/dev/null || die "$_msg"
    elif command -v python3 >/dev/null 2>&1; then
        python3 -c 'import sys, urllib.request; urllib.request.urlopen(sys.argv[1], timeout=20)' \
            "$_url" >/dev/null 2>&1 || die "$_msg"
    fi
}

leuko_need_mmdebstrap() {
    [ "$LEUKO_MMDEBSTRAP" = mmdebstrap ] || return 0
    command -v mmdebstrap >/dev/null 2>&1 && return 0
    say "installing mmdebstrap on the host (apt-get)"
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mmdebstrap; } \
        >/dev/null 2>&1 || die "could not install mmdebstrap with apt-get (no network to the Debian mirror?)"
}

leuko_unshare() {
    # A private mount namespace; inside a chroot (where / is no mount point) the namespace we
    # are in is private already and the propagation cannot be changed.
    if unshare --mount --propagation private true 2>/dev/null; then
        unshare --mount --propagation private "$@"
    else
        unshare --mount --propagation unchanged "$@"
    fi
}

# The host folders to bind into the root filesystem $1 so that the paths $2... are seen inside
# it at their own paths. Each argument that names an existing file or folder (or --opt=PATH)
# counts; paths under /tmp, /proc, /sys and /dev are there anyway. For each, its folder (both
# as written and with symbolic links followed) is shown through its shortest ancestor that
# the root filesystem lacks or has empty, so that no folder of the environment is hidden;
# /root and /home themselves only hold the shell's defaults there and may be covered.
# Prints one folder a line, none inside another. A path in a folder of the environment's own
# (a file directly in /etc or /usr, say) cannot be shown: with $1 = strict, one line on
# stderr and status 2; with $1 = lenient it is left out (the command sees the environment's).
leuko_binds() {
    _bmode=$1
    _broot=$2
    shift 2
    _bout=$(
        for _barg in "$@"; do
            for _bp in "$_barg" "${_barg#--*=}"; do
                [ -e "$_bp" ] || continue
                if [ -d "$_bp" ]; then _bd=$_bp; else _bd=$(dirname -- "$_bp"); fi
                _blog=$(CDPATH='' cd -- "$_bd" 2>/dev/null && pwd -L) || continue
                _bphy=$(CDPATH='' cd -- "$_bd" && pwd -P)
                for _ba in "$_blog" "$_bphy"; do
                    case $_ba in /tmp | /tmp/* | /proc | /proc/* | /sys | /sys/* | /dev | /dev/*) continue ;; esac
                    _bpick="" _bpre="" _brest=${_ba#/}
                    while [ -n "$_brest" ]; do
                        _bpre="$_bpre/${_brest%%/*}"
                        case $_brest in */*) _brest=${_brest#*/} ;; *) _brest="" ;; esac
                        # never through a link of the root filesystem (it may point anywhere)
                        [ -L "$_broot$_bpre" ] && break
                        if [ ! -e "$_broot$_bpre" ] || { [ -d "$_broot$_bpre" ] &&
                            [ -z "$(ls -A "$_broot$_bpre" 2>/dev/null)" ]; }; then
                            _bpick=$_bpre
                            break
                        fi
                    done
                    if [ -z "$_bpick" ]; then
                        case $_ba in /root | /home) _bpick=$_ba ;; esac
                    fi
                    if [ -z "$_bpick" ]; then
                        [ "$_bmode" = strict ] || continue
                        echo "leuko: error: $_bp: the environment has its own ${_bpre:-/}, so it cannot show this path there (use one in another folder)" >&2
                        exit 2
                    fi
                    echo "$_bpick"
                done
            done
        done
    ) || return 2
    [ -n "$_bout" ] || return 0
    printf '%s\n' "$_bout" | LC_ALL=C sort -u | awk '{
        n = split($0, c, "/"); p = ""; keep = 1
        for (i = 2; i < n; i++) { p = p "/" c[i]; if (p in seen) keep = 0 }
        if (keep) { seen[$0] = 1; print }
    }'
}

_leuko_build_locked() {
    # Called with the lock held: nobody else is building, so leftovers are stale.
    _root=$(leuko_root)
    if [ "${1:-}" != rebuild ] && [ -d "$_root" ]; then
        return 0
    fi
    for _stale in "$LEUKO_CACHE"/rootfs-*.tmp.*; do
        [ -e "$_stale" ] || continue
        say "removing the unfinished build $_stale"
        rm -rf --one-file-system "$_stale"
    done
    _mirror=$(leuko_mirror)
    leuko_check_network "$_mirror"
    leuko_check_space
    leuko_need_mmdebstrap
    _tmp="$_root.tmp.$$"
    _t0=$(date +%s)
    say "building the Debian trixie environment in $_root (a few minutes, once)"
    _include=$(leuko_packages | paste -sd, -)
    # In a private mount namespace: if the build is killed, its mounts vanish with it.
    leuko_unshare $LEUKO_MMDEBSTRAP --variant=apt --include="$_include" trixie "$_tmp" "$_mirror" \
        >"$LEUKO_CACHE/build.log" 2>&1 ||
        die "mmdebstrap failed (log: $LEUKO_CACHE/build.log); nothing was installed"
    mkdir -p "$_tmp/var/cache/leuko"
    {
        echo "key=$(leuko_key)"
        echo "built=$(date -u +%Y-%m-%dT%H:%M:%SZ)"
        echo "mirror=$_mirror"
        leuko_packages
    } >"$_tmp/etc/dolfinx_leuko-env"
    if [ -d "$_root" ]; then
        mv "$_root" "$_root.old.$$"
        rm -rf --one-file-system "$_root.old.$$"
    fi
    mv "$_tmp" "$_root"
    say "environment ready after $(($(date +%s) - _t0)) s: $_root"
}

leuko_build() {
    # Build unless present ($1 = rebuild forces it); safe to call concurrently.
    leuko_check_root
    mkdir -p "$LEUKO_CACHE" || die "cannot create the cache folder $LEUKO_CACHE"
    if [ "${1:-}" != rebuild ] && [ -d "$(leuko_root)" ]; then
        return 0
    fi
    exec 9>"$LEUKO_CACHE/.lock"
    if ! flock -n 9; then
        say "another build of the environment is running: waiting for it"
        flock 9
    fi
    _leuko_build_locked "${1:-}"
    exec 9>&-
}

if [ "${LEUKO_ROOTFS_SOURCED:-0}" != 1 ]; then
    case "${1:-}" in
        packages) leuko_packages ;;
        key) leuko_key ;;
        path) leuko_root ;;
        ensure) leuko_build ;;
        rebuild) leuko_build rebuild ;;
        *)
            echo "usage: sh containers/rootfs.sh packages|key|path|ensure|rebuild" >&2
            exit 2
            ;;
    esac
fi
