"""``python -m core_model.camn config|params|prepare|train|generate`` (see docs/camn.md).

config   --config beat|beat_recipe|tiny [--ablation NAME ...] [--json | --markdown]
params   --config beat|beat_recipe|tiny [--ablation NAME ...] [--vocab-size N]
train    --config tiny|beat|beat_recipe --data DIR --out RUN_DIR [--epochs N] [--resume]
         [--init RUN_DIR] [--device cpu|cuda] [--fgd AE_DIR] [--cache-dir DIR]
         [--word-vectors FILE.vec] [--static-filter frozen|reference|none] ...
generate --run RUN_DIR --take PATH_OR_STEM [--data DIR] --out OUT.bvh [--fps 15|take|N]
"""

from __future__ import annotations

import argparse
import json
import sys

from core_model.camn.config import (
    ABLATIONS,
    CONFIGS,
    SEMANTIC_WEIGHTING_MODES,
    TEXT_CONV_INITS,
    config_sources,
    get_config,
)
from core_model.fgd.data import STATIC_FILTERS


def _config_from(args: argparse.Namespace):
    changes = {}
    for option, key in (
        ("batch_size", "batch_size"),
        ("lr", "lr"),
        ("adv_warmup", "adv_warmup_epochs"),
        ("semantic_weighting", "semantic_weighting"),
        ("vocab_size", "vocab_size"),
        ("seed", "seed"),
        ("static_filter", "static_filter"),
        ("text_conv_init", "text_conv_init"),
    ):
        value = getattr(args, option, None)
        if value is not None:
            changes[key] = value
    return get_config(args.config, ablations=args.ablation or [], **changes)


def _shown(value: object) -> str:
    if isinstance(value, list | tuple):
        return ", ".join(_shown(v) for v in value) if value else "none"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _config(args: argparse.Namespace) -> int:
    config = get_config(args.config, ablations=args.ablation or [])
    values = config.to_dict()
    sources = config_sources(args.config, ablations=args.ablation or [])
    if args.json:
        rows = {key: {"value": value, "source": sources[key]} for key, value in values.items()}
        print(json.dumps({"config": config.name, "fields": rows}, indent=2))
    elif args.markdown:
        print(f"| field | `{config.name}` | source |")
        print("|---|---|---|")
        for key, value in values.items():
            print(f"| `{key}` | {_shown(value)} | {sources[key]} |")
    else:
        width = max(len(key) for key in values) + 2
        column = max(len(_shown(value)) for value in values.values()) + 2
        for key, value in values.items():
            print(f"{key:<{width}}{_shown(value):<{column}}{sources[key]}")
    return 0


def _params(args: argparse.Namespace) -> int:
    from core_model.camn.discriminator import ConvDiscriminator
    from core_model.camn.model import CaMN, parameter_breakdown, parameter_count

    config = _config_from(args)
    model = CaMN(config)
    rows = parameter_breakdown(model)
    width = max(len(name) for name, _ in rows) + 2
    label = config.name + "".join(f" -{a}" for a in config.ablations)
    print(f"CaMN ({label}; vocabulary {config.vocab_size}, speakers {config.speakers})")
    for name, count in rows:
        print(f"  {name:<{width}}{count:>12,}")
    total = parameter_count(model)
    print(f"  {'CaMN total':<{width}}{total:>12,}")
    embedding = dict(rows)["Word embedding"]
    print(f"  {'without the word embedding':<{width}}{total - embedding:>12,}")
    print(f"  {'ConvDiscriminator':<{width}}{parameter_count(ConvDiscriminator(config)):>12,}")
    return 0


def _prepare(args: argparse.Namespace) -> int:
    from core_model.camn.data import CamnData

    data = CamnData.build(args.data, cache_dir=args.cache_dir, log=print)
    frames = sum(t.n_frames for t in data.takes.values())
    print(
        f"{len(data.takes)} takes ({frames / 15 / 60:.1f} min at 15 fps) cached in {args.cache_dir}; "
        f"split {len(data.split.train)} / {len(data.split.val)} / {len(data.split.test)} "
        f"(train / val / test); vocabulary {len(data.vocabulary)} words"
    )
    return 0


def _train(args: argparse.Namespace) -> int:
    from core_model.camn.train import train

    summary = train(
        _config_from(args),
        args.data,
        args.out,
        epochs=args.epochs,
        resume=args.resume,
        init=args.init,
        device=args.device,
        fgd_dir=args.fgd,
        cache_dir=args.cache_dir,
        word_vectors=args.word_vectors,
        progress_bar=not args.quiet,
        keep_checkpoints=args.keep,
        num_workers=args.workers,
    )
    if summary.get("best") is not None or summary.get("history"):
        print(json.dumps(summary, indent=2))
    return 0


def _generate(args: argparse.Namespace) -> int:
    from core_model.camn.generate import generate_take

    fps = args.fps
    if fps not in (None, "take"):
        fps = float(fps)
    summary = generate_take(
        args.run,
        args.take,
        args.out,
        data_dir=args.data,
        device=args.device,
        fps=fps,
        speaker=args.speaker,
        cache_dir=args.cache_dir,
    )
    for note in summary["notes"]:
        print(f"note: {note}", file=sys.stderr)
    print(
        f"wrote {summary['out']} ({summary['frames']} frames at {summary['fps']:g} fps, "
        f"{summary['seconds']:.1f} s)"
    )
    return 0


def _add_config_options(parser: argparse.ArgumentParser, *, default: str) -> None:
    parser.add_argument("--config", choices=sorted(CONFIGS), default=default)
    parser.add_argument(
        "--ablation",
        action="append",
        choices=sorted(ABLATIONS),
        help="remove a branch (Table 5); repeatable",
    )
    parser.add_argument("--semantic-weighting", choices=SEMANTIC_WEIGHTING_MODES)


def main(argv: list[str] | None = None) -> int:
    """Run the command line and return its exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m core_model.camn",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    commands = parser.add_subparsers(dest="command", required=True)

    config = commands.add_parser("config", help="print a config's values and their sources")
    config.add_argument("--config", choices=sorted(CONFIGS), default="beat")
    config.add_argument(
        "--ablation", action="append", choices=sorted(ABLATIONS), help="as for train"
    )
    shown = config.add_mutually_exclusive_group()
    shown.add_argument("--json", action="store_true", help="field -> value and source")
    shown.add_argument("--markdown", action="store_true", help="a table (as in docs/camn.md)")

    params = commands.add_parser("params", help="print the parameter count per module")
    _add_config_options(params, default="beat")
    params.add_argument(
        "--vocab-size", type=int, help="word embedding rows (default: the config's)"
    )

    prepare = commands.add_parser("prepare", help="parse and cache a folder's takes (no torch)")
    prepare.add_argument("--data", required=True, help="BEAT-layout folder of takes")
    prepare.add_argument("--cache-dir", required=True, help="cache folder to fill")

    train = commands.add_parser("train", help="train, resume or fine-tune a run")
    _add_config_options(train, default="tiny")
    train.add_argument("--data", required=True, help="BEAT-layout folder of takes")
    train.add_argument("--out", required=True, help="run folder")
    train.add_argument("--epochs", type=int)
    train.add_argument("--resume", action="store_true", help="continue the run in --out")
    train.add_argument("--init", help="fine-tune from this run's best weights")
    train.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    train.add_argument("--fgd", help="FGD autoencoder folder (default: train one in the run)")
    train.add_argument("--cache-dir", help="parsed-take cache (default: RUN_DIR/cache)")
    train.add_argument("--word-vectors", help="fastText .vec text file for the word embedding")
    train.add_argument("--batch-size", type=int)
    train.add_argument("--lr", type=float)
    train.add_argument("--adv-warmup", type=int, help="epochs before the adversarial term")
    train.add_argument("--seed", type=int)
    train.add_argument(
        "--static-filter",
        choices=STATIC_FILTERS,
        help="windows dropped as static: frozen (default), reference or none",
    )
    train.add_argument(
        "--text-conv-init",
        choices=TEXT_CONV_INITS,
        help="text TCN conv init: pytorch (the reference's effective one, default) or normal",
    )
    train.add_argument("--keep", type=int, default=5, help="epoch checkpoints kept (0: all)")
    train.add_argument("--workers", type=int, default=0, help="DataLoader workers")
    train.add_argument("--quiet", action="store_true", help="no progress bar")

    generate = commands.add_parser("generate", help="generate a whole take as BVH")
    generate.add_argument("--run", required=True, help="run folder")
    generate.add_argument("--take", required=True, help="a .bvh path, or a stem in --data")
    generate.add_argument("--data", help="folder of the take (default: the run's data folder)")
    generate.add_argument("--out", required=True, help="BVH file to write")
    generate.add_argument("--fps", help="15 (default), 'take' for the take's rate, or a number")
    generate.add_argument("--speaker", type=int, help="1-based BEAT speaker id to use")
    generate.add_argument("--device", default="cpu")
    generate.add_argument("--cache-dir", help="parsed-take cache (default: RUN_DIR/cache)")

    args = parser.parse_args(argv)
    handlers = {
        "config": _config,
        "params": _params,
        "prepare": _prepare,
        "train": _train,
        "generate": _generate,
    }
    try:
        return handlers[args.command](args)
    except (ValueError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
