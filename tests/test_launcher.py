"""The launcher ./leuko and the environment builder containers/rootfs.sh.

The builder's logic (lock, atomic rename, checks) runs here against a fake mmdebstrap in a
temporary cache folder, so nothing is downloaded and the real environment is not touched.
"""

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.launcher

REPO = Path(__file__).resolve().parent.parent

FAKE = """#!/bin/sh
# fake mmdebstrap: --variant --include SUITE TARGET MIRROR
target=$4
echo "$$" >> "$FAKE_LOG"
mkdir -p "$target/etc" "$target/usr"
echo half > "$target/usr/half-written"
sleep "${FAKE_SLEEP:-0}"
echo done > "$target/usr/complete"
"""


@pytest.fixture
def cache(tmp_path):
    fake = tmp_path / "fake-mmdebstrap"
    fake.write_text(FAKE)
    fake.chmod(0o755)
    mirror = tmp_path / "mirror"
    (mirror / "dists" / "trixie").mkdir(parents=True)
    (mirror / "dists" / "trixie" / "Release").write_text("Suite: trixie\n")
    env = dict(os.environ)
    env.update(
        LEUKO_CACHE=str(tmp_path / "cache"),
        LEUKO_MMDEBSTRAP=str(fake),
        LEUKO_MIRROR=f"file://{mirror}",
        FAKE_LOG=str(tmp_path / "calls.log"),
        LEUKO_NATIVE="0",
    )
    return tmp_path, env


def builder(args, env, **kw):
    return subprocess.run(["sh", str(REPO / "containers" / "rootfs.sh"), *args], env=env,
                          capture_output=True, text=True, **kw)


def root_of(env):
    return Path(builder(["path"], env).stdout.strip())


def calls(tmp):
    log = tmp / "calls.log"
    return len(log.read_text().split()) if log.exists() else 0


def test_dockerfile_and_rootfs_install_the_same_list():
    """Both read containers/packages.txt with the same expression; run the Dockerfile's."""
    docker = (REPO / "containers" / "Dockerfile").read_text()
    assert "COPY containers/packages.txt /tmp/packages.txt" in docker
    start = docker.index("$(sed")
    expr = docker[start + 2: docker.index(")", docker.index("/tmp/packages.txt", start))]
    expr = expr.replace("/tmp/packages.txt", shlex.quote(str(REPO / "containers/packages.txt")))
    from_docker = subprocess.run(["sh", "-c", expr], capture_output=True, text=True,
                                 check=True).stdout.split()
    from_rootfs = builder(["packages"], os.environ).stdout.split()
    assert from_docker == from_rootfs
    assert "python3-dolfinx" in from_rootfs and "libopenblas0-pthread" in from_rootfs
    assert len(set(from_rootfs)) == len(from_rootfs)


def test_key_changes_with_the_list(tmp_path):
    env = dict(os.environ)
    k0 = builder(["key"], env).stdout.strip()
    pk = tmp_path / "packages.txt"
    pk.write_text((REPO / "containers/packages.txt").read_text() + "python3-sympy\n")
    env["LEUKO_PACKAGES_FILE"] = str(pk)
    k1 = builder(["key"], env).stdout.strip()
    assert len(k0) == 16 and k0 != k1


def test_concurrent_builds_build_once(cache):
    tmp, env = cache
    env["FAKE_SLEEP"] = "2"
    p1 = subprocess.Popen(["sh", str(REPO / "containers/rootfs.sh"), "ensure"], env=env,
                          stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    p2 = subprocess.Popen(["sh", str(REPO / "containers/rootfs.sh"), "ensure"], env=env,
                          stderr=subprocess.PIPE, text=True)
    e1, e2 = p1.communicate(timeout=60)[1], p2.communicate(timeout=60)[1]
    assert p1.returncode == 0 and p2.returncode == 0, (e1, e2)
    assert calls(tmp) == 1
    assert "waiting" in e2
    root = root_of(env)
    assert (root / "usr" / "complete").exists()
    assert (root / "etc" / "dolfinx_leuko-env").exists()
    # a third call finds it built and does nothing
    assert builder(["ensure"], env).returncode == 0 and calls(tmp) == 1


def test_killed_build_is_not_mistaken_for_finished(cache):
    tmp, env = cache
    env["FAKE_SLEEP"] = "30"
    p = subprocess.Popen(["sh", str(REPO / "containers/rootfs.sh"), "ensure"], env=env,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 20
    while calls(tmp) == 0 and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    root = root_of(env)
    assert not root.exists()
    assert list(root.parent.glob(root.name + ".tmp.*"))  # the half-written build is there
    env["FAKE_SLEEP"] = "0"
    r = builder(["ensure"], env)
    assert r.returncode == 0, r.stderr
    assert "removing the unfinished build" in r.stderr
    assert calls(tmp) == 2 and (root / "usr" / "complete").exists()
    assert not list(root.parent.glob(root.name + ".tmp.*"))


def one_line_error(r, *words):
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("leuko: ")
    for w in words:
        assert w in lines[0], lines[0]


def test_no_network(cache):
    tmp, env = cache
    env["LEUKO_MIRROR"] = "http://127.0.0.1:9/debian"
    r = builder(["ensure"], env)
    one_line_error(r, "cannot reach the Debian mirror", "127.0.0.1:9")
    assert calls(tmp) == 0 and not root_of(env).exists()


def test_not_enough_space(cache):
    tmp, env = cache
    env["LEUKO_MIN_FREE_KB"] = str(10**12)
    r = builder(["ensure"], env)
    one_line_error(r, "MB free", "needs 1000000000 MB")
    assert calls(tmp) == 0


def test_not_root(cache):
    tmp, env = cache
    os.chmod(tmp, 0o755)
    r = subprocess.run(["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups",
                        "sh", str(REPO / "leuko"), "env", "build"], env=env,
                       capture_output=True, text=True)
    one_line_error(r, "needs root")


def test_unknown_subcommand():
    r = subprocess.run(["sh", str(REPO / "leuko"), "frobnicate"], capture_output=True, text=True)
    assert r.returncode == 2
    one_line_error(r, "leuko: error: unknown command 'frobnicate'", "run", "test", "params")


@pytest.mark.parametrize("np_", ["two", "abc", "0", "-1", "1.5"])
def test_bad_np_is_refused_with_status_2(np_):
    r = subprocess.run(["sh", str(REPO / "leuko"), "run", "--np", np_], capture_output=True,
                       text=True)
    assert r.returncode == 2
    one_line_error(r, f"leuko: error: --np '{np_}': expected a positive whole number of MPI "
                      "ranks")


def test_other_launcher_input_errors_have_status_2(tmp_path):
    for args, words in ((["run", "--resume", str(tmp_path / "none")], "--resume"),
                        (["run", "--out"], "--out needs a folder"),
                        (["env", "frob"], "env frob: expected one of build, rebuild")):
        r = subprocess.run(["sh", str(REPO / "leuko"), *args], capture_output=True, text=True)
        assert r.returncode == 2, (args, r.stderr)
        one_line_error(r, "leuko: error: ", words)


def test_version_is_the_packages():
    import dolfinx_leuko

    r = subprocess.run(["sh", str(REPO / "leuko"), "--version"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"dolfinx_leuko {dolfinx_leuko.__version__}"
    py = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "--version"],
                        capture_output=True, text=True, cwd=REPO)
    assert py.stdout.strip() == r.stdout.strip()
    pyproject = (REPO / "pyproject.toml").read_text()
    assert f'version = "{dolfinx_leuko.__version__}"' in pyproject


def test_params_is_the_python_params():
    r = subprocess.run(["sh", str(REPO / "leuko"), "params"], capture_output=True, text=True)
    py = subprocess.run([sys.executable, "-m", "dolfinx_leuko", "params"], capture_output=True,
                        text=True, cwd=REPO)
    assert r.returncode == 0 and py.returncode == 0, (r.stderr, py.stderr)
    assert r.stdout == py.stdout
    assert r.stdout.splitlines()[0].split()[:2] == ["cell_radius", "R_c"]


def launcher_commands():
    """The subcommands ./leuko help lists."""
    text = subprocess.run(["sh", str(REPO / "leuko"), "help"], capture_output=True,
                          text=True).stdout
    lines = text.split("\n\n")[1].splitlines()
    return {ln.split()[0] for ln in lines if ln.startswith("  ") and not ln.startswith("   ")}


def test_entry_point_and_launcher_have_the_same_subcommands():
    import tomllib

    from dolfinx_leuko.cli import COMMANDS, build_parser

    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"leuko": "dolfinx_leuko.cli:main"}
    listed = launcher_commands()
    assert listed == set(COMMANDS) | {"--version"}
    sub = build_parser()._subparsers._group_actions[0].choices
    assert set(sub) == set(COMMANDS)
    # and the launcher dispatches each of them (none is an unknown command)
    for cmd in COMMANDS:
        r = subprocess.run(["sh", "-c", f"sed -n '/^case $cmd in/,$p' {REPO / 'leuko'}"],
                           capture_output=True, text=True)
        assert any(cmd in ln.split(")")[0].replace("|", " ").split()
                   for ln in r.stdout.splitlines() if ")" in ln), cmd


def test_np_is_in_the_help_of_run():
    r = subprocess.run(["sh", str(REPO / "leuko"), "run", "--help"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    assert "--np N" in r.stdout and "MPI ranks" in r.stdout


def test_dry_run_creates_no_out_folder(tmp_path):
    r = subprocess.run(["sh", str(REPO / "leuko"), "run", "--dry-run", "--out",
                        str(tmp_path / "new")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["dry_run"] is True
    assert not (tmp_path / "new").exists()


def binds(root, *paths, mode="strict"):
    """leuko_binds of containers/rootfs.sh against the root filesystem ``root``."""
    env = dict(os.environ, LEUKO_ROOTFS_SOURCED="1")
    script = (f". {shlex.quote(str(REPO / 'containers/rootfs.sh'))}; set +e; "
              f'leuko_binds {mode} "$@"')
    return subprocess.run(["sh", "-c", script, "sh", str(root), *map(str, paths)], env=env,
                          capture_output=True, text=True)


@pytest.fixture
def outside():
    """A folder outside /tmp, the repository and the current folder (under /var/tmp)."""
    d = Path(tempfile.mkdtemp(prefix="leuko-test-", dir="/var/tmp"))
    yield d
    shutil.rmtree(d, ignore_errors=True)


def test_the_folders_bound_for_given_paths(tmp_path, outside):
    root = tmp_path / "root"
    for d in ("etc", "usr/lib", "var/tmp", "var/lib/dpkg", "root", "home"):
        (root / d).mkdir(parents=True)
    (root / "etc" / "passwd").write_text("")
    (root / "root" / ".bashrc").write_text("")
    (root / "var/lib/dpkg/status").write_text("")
    (outside / "a b").mkdir()
    (outside / "a b" / "my.toml").write_text("")
    r = binds(root, outside / "a b" / "my.toml", f"--out={outside}/a b", "no-such-file",
              "/tmp", "/proc/self", "--set", "mesh.level=1")
    assert r.returncode == 0, r.stderr
    # /var/tmp is empty in the root filesystem: the whole of it, once; nothing for the others
    assert r.stdout.splitlines() == ["/var/tmp"]
    here = Path.cwd()
    r = binds(root, here, "/root")
    assert r.returncode == 0, r.stderr
    # the top folder of the working folder, unless that is /tmp (always bound)
    top = {"/" + here.parts[1]} - {"/tmp"}
    assert r.stdout.splitlines() == sorted(top | {"/root"})
    # a folder of the environment's own is not covered; a new one inside it is
    r = binds(root, "/etc/os-release")
    assert r.returncode == 2 and r.stdout == ""
    one_line_error(r, "leuko: error: /etc/os-release: the environment has its own /etc")
    assert binds(root, "/etc/os-release", mode="lenient").stdout == ""
    link = outside / "link"
    link.symlink_to("/var/lib")
    r = binds(root, link)  # the link's folder and, through it, /var/lib: the environment's
    assert r.returncode == 2 and "its own /var/lib" in r.stderr


MOUNT = """#!/usr/bin/env python3
# mount(8) for the tests (the environment has no util-linux mount): -t TYPE, --bind, --rbind
import ctypes, os, sys
a = sys.argv[1:]
fstype, flags = None, 0
if a[0] == "-t":
    fstype, a = a[1], a[2:]
elif a[0] in ("--bind", "--rbind"):
    flags, a = 4096 | (16384 if a[0] == "--rbind" else 0), a[1:]
libc = ctypes.CDLL(None, use_errno=True)
if libc.mount(a[0].encode(), a[1].encode(), fstype and fstype.encode(), flags, None):
    sys.exit(f"mount {a}: {os.strerror(ctypes.get_errno())}")
"""


def test_paths_anywhere_are_seen_in_the_root_filesystem(cache, outside):
    """./leuko in its root filesystem (chroot) finds a scene in /var/tmp and writes there.

    The root filesystem is this one bound again, with an empty /var/tmp over it: the scene
    is seen only if the launcher binds its folder in.
    """
    tmp, env = cache
    root = root_of(env)
    root.mkdir(parents=True)
    shim = tmp / "bin"
    shim.mkdir()
    (shim / "mount").write_text(MOUNT)
    (shim / "mount").chmod(0o755)
    env["PATH"] = f"{shim}:{env['PATH']}"
    shutil.copy(REPO / "scenes" / "drag.toml", outside / "my.toml")
    leuko = shlex.quote(str(REPO / "leuko"))
    setup = (f"mount --bind / {root} && mount -t tmpfs tmpfs {root}/var/tmp && "
             f"test ! -e {root}{outside} || exit 99; ")

    def in_root(cmd, cwd=REPO):
        return subprocess.run(["unshare", "--mount", "--propagation", "unchanged", "sh", "-c",
                               setup + cmd], env=env, cwd=cwd, capture_output=True, text=True)

    probe = in_root("true")
    if probe.returncode != 0:
        pytest.skip(f"no mounts here: {probe.stderr.strip()[:200]}")
    r = in_root(f"sh {leuko} run {outside}/my.toml --dry-run")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["scene"]["source"] == f"{outside}/my.toml"
    r = in_root(f"sh {leuko} report {outside} --out {outside}/report")
    assert r.returncode == 0, r.stderr
    assert (outside / "report" / "report.md").exists()
    r = in_root(f"cd {outside} && sh {leuko} run my.toml --dry-run --out here")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["output_folder"] == "here"
    r = in_root(f"sh {leuko} run /etc/os-release --dry-run")
    assert r.returncode == 2
    one_line_error(r, "leuko: error: /etc/os-release: the environment has its own /etc")
    r = in_root(f"cd / && sh {leuko} run --dry-run")
    assert r.returncode == 2
    one_line_error(r, "leuko: error: the environment has its own /: run ./leuko from another")


def test_python_in_the_environment():
    r = subprocess.run(["sh", str(REPO / "leuko"), "python", "-c",
                        "import dolfinx, dolfinx_leuko; print(dolfinx.__version__)"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "0.9.0"
