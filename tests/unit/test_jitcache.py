"""spg.core.jitcache: cached kernels are dropped when any kernel source changes."""
from pathlib import Path

from spg.core import jitcache


def _tree(tmp_path: Path) -> Path:
    root = tmp_path / "pkg"
    for layer, src in (("a", "def f():\n    return 1\n"), ("b", "from ..a.kernels.k import f\n")):
        k = root / layer / "kernels"
        (k / "__pycache__").mkdir(parents=True)
        (k / "k.py").write_text(src)
        (k / "__pycache__" / "k.f-1.py311.nbi").write_text("index")
        (k / "__pycache__" / "k.f-1.py311.1.nbc").write_text("code")
    return root


def _cached(root: Path) -> list:
    return sorted(p.name for p in root.rglob("*.nb[ic]"))


def test_a_fresh_tree_is_stamped_so_its_first_caches_are_kept(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    root = tmp_path / "pkg"
    (root / "a" / "kernels").mkdir(parents=True)
    (root / "a" / "kernels" / "k.py").write_text("x = 1\n")
    assert jitcache.ensure_consistent(root) == 0
    (root / "a" / "kernels" / "__pycache__" / "k.f-1.py311.nbi").write_text("index")  # the first compile
    assert jitcache.ensure_consistent(root) == 0
    assert len(_cached(root)) == 1


def test_a_first_import_drops_unstamped_caches_then_keeps_them(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    root = _tree(tmp_path)
    assert jitcache.ensure_consistent(root) == 4  # no stamp yet: nothing known about the caches
    assert _cached(root) == []
    for d in jitcache.kernel_dirs(root):
        (d / "__pycache__" / "k.g-2.py311.nbi").write_text("index")  # numba caches again
    assert jitcache.ensure_consistent(root) == 0  # sources unchanged: the caches stay
    assert len(_cached(root)) == 2


def test_an_edit_in_one_kernel_module_drops_the_caches_of_all(tmp_path, monkeypatch):
    """The inlining module b keeps its own source; a change in a only must still drop b's cache."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    root = _tree(tmp_path)
    jitcache.ensure_consistent(root)
    for d in jitcache.kernel_dirs(root):
        (d / "__pycache__" / "k.g-2.py311.nbi").write_text("index")
    (root / "a" / "kernels" / "k.py").write_text("def f():\n    return 2\n")
    assert jitcache.ensure_consistent(root) == 2
    assert _cached(root) == []


def test_nothing_is_done_with_a_cache_dir_of_its_own(tmp_path, monkeypatch):
    root = _tree(tmp_path)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    assert jitcache.ensure_consistent(root) == 0
    assert len(_cached(root)) == 4


def test_the_package_is_stamped_after_import():
    import os

    import spg  # noqa: F401

    if os.environ.get("NUMBA_CACHE_DIR"):
        return  # CI compiles into a fresh directory of its own; nothing is stamped in the tree
    want = jitcache.digest(jitcache.kernel_dirs())
    for d in jitcache.kernel_dirs():
        if not os.access(d, os.W_OK):
            continue  # a read-only installation is left alone
        stamp = d / "__pycache__" / jitcache.STAMP
        assert stamp.read_text().strip() == want
