"""``python -m core_model.fgd train --data DIR --out AE_DIR [--epochs N] [--static-filter RULE]``."""

from __future__ import annotations

import argparse
import sys

from core_model.fgd.data import DEFAULT_STATIC_FILTER, STATIC_FILTERS


def main(argv: list[str] | None = None) -> int:
    """Run the command line and return its exit status."""
    parser = argparse.ArgumentParser(prog="python -m core_model.fgd", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    train = commands.add_parser("train", help="train the FGD motion autoencoder on BVH takes")
    train.add_argument("--data", required=True, help="folder of BVH takes (searched recursively)")
    train.add_argument("--out", required=True, help="AE folder to write")
    train.add_argument("--epochs", type=int, default=50)
    train.add_argument("--batch-size", type=int, default=256)
    train.add_argument("--lr", type=float, default=1e-3)
    train.add_argument("--seed", type=int, default=2021)
    train.add_argument(
        "--static-filter",
        choices=STATIC_FILTERS,
        default=DEFAULT_STATIC_FILTER,
        help="training windows dropped as static: frozen (barely moving, the default), "
        "reference (near the data's mean pose, the reference code's rule) or none",
    )
    args = parser.parse_args(argv)

    from core_model.fgd.train import train_autoencoder

    try:
        summary = train_autoencoder(
            args.data,
            args.out,
            epochs=args.epochs,
            batch_size=args.batch_size,
            learning_rate=args.lr,
            seed=args.seed,
            static_filter=args.static_filter,
        )
    except (ValueError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    training = summary["training"]
    print(f"wrote {args.out} ({training['windows']} windows, {training['seconds']} s)")  # type: ignore[index]
    return 0


if __name__ == "__main__":
    sys.exit(main())
