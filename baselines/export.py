"""Write the pickle-free actor of SB3 checkpoints: ``python -m baselines.export FOLDER [FOLDER ...]``.

For each checkpoint folder (``best_model.zip`` + ``meta.json``) it unpickles the zip
(so run it only on checkpoints you trust, such as the ones this repository trained)
and writes ``actor.safetensors`` and ``actor.json`` beside it (:mod:`baselines.actor`),
which is what ``load_policy`` reads by default. Training writes them itself; this
converts older runs. ``--all`` converts every folder under ``baselines/checkpoints``.
"""

from __future__ import annotations

from pathlib import Path

from agents.policy import CHECKPOINTS, _load_sb3, _read_meta

from .actor import export_actor
from .helptext import command_parser


def export_folder(folder: Path) -> None:
    meta = _read_meta(folder / "meta.json")
    model, _ = _load_sb3(folder / "best_model.zip", meta, "cpu")
    export_actor(model, folder, meta)


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m baselines.export", __doc__)
    ap.add_argument("folders", nargs="*", type=Path)
    ap.add_argument("--all", action="store_true", help="every checkpoint folder under baselines/checkpoints")
    args = ap.parse_args(argv)
    folders = list(args.folders)
    if args.all:
        folders += sorted(p.parent for p in CHECKPOINTS.glob("**/best_model.zip"))
    for folder in folders:
        export_folder(folder)
        print(f"  {folder}: actor.safetensors, actor.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
