"""The launcher ./leuko and the environment builder containers/rootfs.sh.

The builder's logic (lock, atomic rename, checks) runs here against a fake mmdebstrap in a
temporary cache folder, so nothing is downloaded and the real environment is not touched.
"""

import os
import shlex
import signal
import subprocess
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
    one_line_error(r, "unknown command 'frobnicate'", "run", "test")


def test_bad_np_is_refused():
    r = subprocess.run(["sh", str(REPO / "leuko"), "run", "--np", "two"], capture_output=True,
                       text=True)
    one_line_error(r, "--np must be a positive whole number", "'two'")


def test_python_in_the_environment():
    r = subprocess.run(["sh", str(REPO / "leuko"), "python", "-c",
                        "import dolfinx, dolfinx_leuko; print(dolfinx.__version__)"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "0.9.0"
