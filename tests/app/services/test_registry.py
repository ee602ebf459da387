"""app.services.registry: paths stay inside the checkpoints folder; broken shipped agents are skipped."""
from __future__ import annotations

import pytest

from app.services.errors import BadPath, DomainError, NotFound, OutsideFolder
from app.services.registry import Registry


def test_missing_agents_folder_is_empty(tmp_path):
    reg = Registry(tmp_path / "nothing", tmp_path)
    assert reg.list() == []
    with pytest.raises(NotFound) as e:
        reg.get("toy-product")
    assert e.value.field == "agent"


def test_broken_shipped_agent_is_skipped(tmp_path, layout_root):
    import shutil

    shutil.copytree(layout_root / "checkpoints" / "broken", tmp_path / "agents" / "broken")
    shutil.copytree(layout_root / "agents" / "toy-product", tmp_path / "agents" / "toy-product")
    (tmp_path / "agents" / "empty").mkdir()
    reg = Registry(tmp_path / "agents", tmp_path)
    assert [e.id for e in reg.list()] == ["toy-product"]


@pytest.mark.parametrize("path", ["..", "a/../..", "/tmp", "~/x", "a\\..\\b"])
def test_resolve_refuses(tmp_path, path):
    reg = Registry(tmp_path, tmp_path)
    with pytest.raises(DomainError) as e:
        reg.resolve_checkpoint_path(path)
    assert isinstance(e.value, (BadPath, OutsideFolder)) and e.value.field == "path"


def test_resolve_inside(tmp_path):
    (tmp_path / "a" / "b").mkdir(parents=True)
    (tmp_path / "link").symlink_to(tmp_path / "a")          # a link that stays inside is fine
    reg = Registry(tmp_path / "agents", tmp_path)
    assert reg.resolve_checkpoint_path("a/b") == (tmp_path / "a" / "b").resolve()
    assert reg.resolve_checkpoint_path("link/b") == (tmp_path / "a" / "b").resolve()
