"""The `block` verb: your own block with the block kit (fmus.kit, docs/own-block.md): new, build."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from .verbs import help_of

EPILOG = """examples:
  quadcosim block new MyAttitude --interface attitude-controller   writes my_attitude.py, a template that builds
  quadcosim block build my_attitude.py                             build/fmus/MyAttitude.fmu and build/fmus3/...
  quadcosim block build my_attitude.py --out results/blocks
"""


def cmd_block_new(args: argparse.Namespace) -> int:
    from fmus.user_blocks import module_name, template

    try:
        text = template(args.name, args.interface)
    except ValueError as error:
        raise InputError(str(error)) from None
    out = Path(args.out) if args.out else Path(f"{module_name(args.name)}.py")
    if out.exists() and not args.force:
        raise InputError(f"{out} exists: choose another --out, or --force to replace it")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out} ({args.interface}); build it with: quadcosim block build {out}")
    return 0


def cmd_block_build(args: argparse.Namespace) -> int:
    from fmus.user_blocks import UserBlockError, build_user_block

    path = Path(args.file)
    out = Path(args.out) if args.out else path.resolve().parent / "build"
    try:
        written = build_user_block(path, out)
    except UserBlockError as error:
        raise InputError(str(error)) from None
    for fmu, version in zip(written, ("2.0", "3.0")):
        print(f"built {fmu} (FMI {version})")
    return 0


def add_parsers(sub) -> None:
    from fmus.user_blocks import INTERFACES

    p = sub.add_parser("block", help=help_of("block"), epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Write your own block with the block kit (fmus.kit) and build it into FMI 2.0 and "
                                   "3.0 FMUs like ours: FMU state, units, dependencies, a documentation page, "
                                   "byte-reproducible (docs/own-block.md).")
    verbs = p.add_subparsers(dest="block_verb", metavar="new|build")
    verbs.required = True
    new = verbs.add_parser("new", help="write a commented template of a block with one of our interfaces")
    new.add_argument("name", metavar="NAME", help="the block's class name, e.g. MyAttitudeController")
    new.add_argument("--interface", required=True, choices=list(INTERFACES),
                     help="whose inputs and outputs the block takes (docs/blocks.md)")
    new.add_argument("--out", metavar="FILE", help="the file to write (default: the name in snake case, .py)")
    new.add_argument("--force", action="store_true", help="replace an existing file")
    new.set_defaults(func=cmd_block_new)
    build = verbs.add_parser("build", help="build a block file (and the local modules it imports) into FMUs")
    build.add_argument("file", metavar="FILE", help="the block's Python file")
    build.add_argument("--out", metavar="DIR",
                       help="output folder: DIR/fmus/NAME.fmu (FMI 2.0) and DIR/fmus3/NAME.fmu (FMI 3.0); "
                            "default: build/ beside FILE")
    build.set_defaults(func=cmd_block_build)
