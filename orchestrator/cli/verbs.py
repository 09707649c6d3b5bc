"""The verbs of `quadcosim`, each with the CLI module that defines it and its one line of help.

A verb's module (and with it the library it calls) is imported only when that verb runs or shows its own
--help, so that `quadcosim --help` and the light verbs start quickly.
"""

from __future__ import annotations

#: verb -> (the module of orchestrator.cli that defines its parser, its one line of help), in --help's order
VERBS: dict[str, tuple[str, str]] = {
    "build": ("run", "build the FMUs into build/fmus/ (FMI 2.0) and build/fmus3/ (FMI 3.0) and pack build/quadrotor.ssp"),
    "init": ("run", "copy the example systems and parameter sets into a folder, to edit them"),
    "run": ("run", "co-simulate an .ssd/.ssp (default: ssp/SystemStructure.ssd)"),
    "animate": ("run", "a 3-D animation (GIF, and MP4 with ffmpeg) of a flight from its results"),
    "validate": ("run", "list every problem of .ssd/.ssp files (exit 0 only if there are none)"),
    "pack": ("run", "pack an .ssd and everything it references into a self-contained .ssp"),
    "diagram": ("run", "draw the wiring of an .ssd/.ssp as a block diagram (SVG or PNG)"),
    "compare": ("compare", "compare the ISMC's switching functions (sign, sat, quasi, tanh, erf): table, figures, "
                           "conclusion"),
    "sweep": ("sweep", "run every case of a parameter sweep file on Dask and write results.csv and a report"),
    "analyze": ("analyze", "linear analysis of the ISMC attitude loop: margins, poles, limit cycles (model §18)"),
    "study": ("study", "the paper's claims examined: ideal and realistic worlds, Monte Carlo, margins"),
    "block": ("block", "your own block with the block kit: a template (block new), its FMUs (block build)"),
    "evaluate": ("evaluate", "score an attitude-controller FMU of any tool: the study's scenarios, beside ours"),
    "design": ("design", "design a baseline controller for a system: lqg (LQR + Kalman filter, model §21)"),
}


def help_of(verb: str) -> str:
    """The verb's one line of help (for its module's add_parser)."""
    return VERBS[verb][1]
