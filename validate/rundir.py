"""Run directories (docs/validation.md): ``<root>/<system>/<run-id>/``, never shared between runs.

Every file is written as ``<name>.partial`` and renamed when complete, so a final name always
holds a complete file; the directory is created exclusively, so two runs never write into one;
names are checked so nothing lands outside the chosen root. ``manifest.json`` lists the files
with their SHA-256, the statuses, seeds and versions.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import secrets
import shutil
import time
from pathlib import Path

from planner.errors import ConfigError, OutputError

_SAFE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")


def check_name(name: str, what: str) -> str:
    """A plain file or directory name: a letter or digit, then letters, digits, '.', '_', '-'."""
    if not _SAFE.match(name) or name in (".", "..") or ".." in name:
        raise ConfigError(f"{what} {name!r}: start with a letter or digit, then use letters, "
                          f"digits, '.', '_' and '-' only (at most 100)")
    return name


def new_run_id() -> str:
    return time.strftime("%Y%m%d-%H%M%S") + "-" + secrets.token_hex(3)


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


MADE: list[Path] = []  # the run directories this process made, in order


class RunDir:
    """A fresh run directory under ``root``."""

    def __init__(self, root: str | Path, system: str, run_id: str | None = None):
        check_name(system, "system")
        self.run_id = check_name(run_id, "run id") if run_id else new_run_id()
        root = Path(root)
        if root.is_symlink():
            raise ConfigError(f"{root}: the output root must not be a symbolic link")
        self.path = root / system / self.run_id
        # the directories this run makes, outermost first: what discard() may take away again
        self._made = [d for d in (*reversed(self.path.parents), self.path) if not d.exists()]
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.mkdir()
        except FileExistsError:
            raise ConfigError(f"{self.path}: a run with this id exists; choose another "
                              "--run-id") from None
        except OSError as e:
            raise OutputError(f"{self.path}: cannot create the run directory ({e})") from None
        self.manifest: dict = {"run_id": self.run_id, "system": system, "files": {}}
        MADE.append(self.path)

    def discard(self) -> None:
        """Remove this run directory and the directories made for it (the system's folder, the
        output root) that are left empty: a refused run leaves nothing behind."""
        shutil.rmtree(self.path, ignore_errors=True)
        for d in reversed(getattr(self, "_made", [])[:-1]):
            try:
                d.rmdir()  # only if empty: another run may have written there meanwhile
            except OSError:
                break

    @classmethod
    def reopen(cls, path: str | Path) -> RunDir:
        """An existing run directory, to finish what it started (its manifest rebuilt from
        the files in it)."""
        path = Path(path)
        if not path.is_dir():
            raise ConfigError(f"{path}: no such run directory")
        run = cls.__new__(cls)
        run.run_id, run.path = path.name, path
        run.manifest = {"run_id": path.name, "system": path.parent.name, "files": {}}
        for f in sorted(path.iterdir()):
            if f.is_file() and not f.name.endswith(".partial"):
                run.record(f.name)
        return run

    def file(self, name: str) -> Path:
        return self.path / check_name(name, "file name")

    def partial(self, name: str) -> Path:
        return self.path / (check_name(name, "file name") + ".partial")

    def publish(self, name: str) -> Path:
        """Rename ``name.partial`` to ``name`` and record its hash."""
        final = self.file(name)
        try:
            os.replace(self.partial(name), final)
        except OSError as e:
            raise OutputError(f"{final}: cannot publish ({e})") from None
        self.manifest["files"][name] = {"sha256": sha256(final), "bytes": final.stat().st_size}
        return final

    def write_text(self, name: str, text: str) -> Path:
        tmp = self.partial(name)
        try:
            with tmp.open("w") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
        except OSError as e:
            raise OutputError(f"{tmp}: cannot write ({e})") from None
        return self.publish(name)

    def record(self, name: str) -> None:
        """Record a file written in place by a tool (e.g. IPOPT's log) in the manifest."""
        path = self.file(name)
        if path.exists():
            self.manifest["files"][name] = {"sha256": sha256(path),
                                            "bytes": path.stat().st_size}

    def write_manifest(self, **fields) -> Path:
        self.manifest.update(fields)
        return self.write_text("manifest.json", json.dumps(self.manifest, indent=2,
                                                           sort_keys=True) + "\n")
