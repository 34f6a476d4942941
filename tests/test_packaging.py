"""The wheel ships kernels/ as fastfeat.kernels and installs no other top-level name."""
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(ROOT)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail(f"building the wheel failed:\n{proc.stderr[-2000:]}")
    return next(out.glob("fastfeat-*.whl"))


def test_wheel_top_level_is_fastfeat_only(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith((".dist-info", ".data"))}
    assert top == {"fastfeat"}, top
    # every package folder of the source tree is in the wheel
    for pkg in ["fastfeat", "fastfeat/io", "fastfeat/kernels"]:
        assert f"{pkg}/__init__.py" in names, pkg
    sub = {p.parent.relative_to(ROOT / "fastfeat").as_posix() for p in (ROOT / "fastfeat").rglob("*.py")}
    for s in sub - {"."}:
        assert f"fastfeat/{s}/__init__.py" in names, s
    assert "fastfeat/kernels/grow.py" in names
    assert not any(n.startswith(("kernels/", "tests/", "benchmarks/")) for n in names)


def test_installed_wheel_imports_kernels(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
                   check=True)
    code = ("import fastfeat, fastfeat.io, fastfeat.cli, fastfeat.kernels.grow as g; "
            "assert fastfeat.__file__.startswith(%r), fastfeat.__file__; print(g.__name__)" % str(target))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "fastfeat.kernels.grow"
