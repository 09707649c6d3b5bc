"""A saved co-simulation: every FMU's serialized state at one communication point, with what the master
needs to go on from there (the time on the run's grid, the outputs it had read), in a file.

The file is JSON (floats exact, FMU states base64) headed by its format; it names the system's components
and each FMU's GUID, so a state of another system or another build of an FMU is refused before anything
is restored (and each of our FMUs checks its own state again).
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError

FORMAT = "quadcosim-saved-state 1"


@dataclass
class ComponentState:
    guid: str
    model: str
    data: bytes


@dataclass
class SavedState:
    """Every FMU's state at step `step_index` of a run on the grid start_time + k * step."""

    system: str  # the system's name, for messages
    time: float
    start_time: float
    step: float
    step_index: int
    components: dict[str, ComponentState]
    outputs: dict[str, float | str]  # the master's copy of the outputs read at that point

    def write(self, path: Path) -> Path:
        """Write the state to `path` (replaced atomically)."""
        path = Path(path)
        doc = {"format": FORMAT, "system": self.system, "time": self.time, "start_time": self.start_time,
               "step": self.step, "step_index": self.step_index,
               "components": {name: {"guid": c.guid, "model": c.model, "data": base64.b64encode(c.data).decode()}
                              for name, c in self.components.items()},
               "outputs": self.outputs}
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".part")
        tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        tmp.replace(path)
        return path

    @classmethod
    def read(cls, path: Path) -> "SavedState":
        """Read a state file. Raises: InputError naming the file for a missing, malformed or foreign file."""
        path = Path(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError("state file not found", file=path) from None
        except (OSError, UnicodeDecodeError, ValueError) as error:
            raise InputError(f"not a quadcosim state file ({error})", file=path) from None
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise InputError(f"not a quadcosim state file (format {doc.get('format') if isinstance(doc, dict) else None!r}, "
                             f"expected {FORMAT!r})", file=path)
        try:
            components = {str(name): ComponentState(str(c["guid"]), str(c["model"]), base64.b64decode(c["data"]))
                          for name, c in doc["components"].items()}
            state = cls(str(doc["system"]), float(doc["time"]), float(doc["start_time"]), float(doc["step"]),
                        int(doc["step_index"]), components, {str(k): (v if isinstance(v, str) else float(v)) for k, v in doc["outputs"].items()})
        except (KeyError, TypeError, ValueError, AttributeError) as error:
            raise InputError(f"the state file is malformed ({type(error).__name__}: {error})", file=path) from None
        if not (math.isfinite(state.time) and math.isfinite(state.step) and state.step > 0 and state.step_index >= 0):
            raise InputError("the state file's time or step is not valid", file=path)
        return state
