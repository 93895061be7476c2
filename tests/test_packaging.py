"""Packaging: every sub-package is listed in pyproject.toml, bundled arms are found, README runs."""

from __future__ import annotations

import re
import tomllib

from conftest import ROOT

import mmm
from mmm.description import bundled, bundled_names


def test_every_subpackage_is_listed():
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {"mmm"} | {"mmm." + p.parent.name for p in (ROOT / "mmm").glob("*/__init__.py")}
    assert found <= listed, f"add {sorted(found - listed)} to [tool.setuptools] packages"
    assert "mmm.urdf" in listed


def test_bundled_paper_arm():
    assert "paper_4dof.urdf" in bundled_names()
    assert bundled("paper_4dof.urdf").read_text() == (ROOT / "urdf" / "paper_4dof.urdf").read_text()


def test_bundled_missing_names_choices():
    import pytest

    with pytest.raises(mmm.MissingFileError, match=r"paper_4dof\.urdf"):
        bundled("nope.urdf")


def test_public_api_is_exported():
    for name in mmm.__all__:
        assert hasattr(mmm, name), name


def test_readme_example_runs(monkeypatch):
    """The README's Python example runs as printed (keeps README in sync with the API)."""
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)
    assert "arm" in namespace and "plan" in namespace
    plan = namespace["plan"]
    assert plan.q.shape == (len(namespace["path"].t), namespace["arm"].n_joints)


def test_distribution_name_is_free_of_the_unrelated_mmm():
    """The distribution is ``macromicro`` (``mmm`` on the index is another project), the import
    package ``mmm`` and the console script ``mmm``; build and twine are in the dev extra, tqdm
    a dependency, and CI builds, checks and smoke-tests the wheel."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["name"] == "macromicro"
    assert meta["scripts"] == {"mmm": "mmm.cli:main"}
    dev = " ".join(meta["optional-dependencies"]["dev"])
    assert "build" in dev and "twine" in dev
    assert any(d.startswith("tqdm") for d in meta["dependencies"])
    ci = (ROOT / ".ci" / "run").read_text()
    for step in ("python -m build", "twine check", ".ci/smoke.py", "pip install -q .ci-dist/*.whl"):
        assert step in ci, step


def test_installed_metadata_names_the_distribution():
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        dist = distribution("macromicro")
    except PackageNotFoundError:  # pragma: no cover - an old install under the former name
        import pytest

        pytest.skip("reinstall with pip install -e '.[dev]' (the distribution was renamed)")
    assert dist.version == mmm.__version__
