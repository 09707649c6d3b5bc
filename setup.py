"""Packaging beyond what pyproject.toml can say: the repository's ssp/ folder (the example systems, their
parameter sets and the sweep files) is installed as the package data folder orchestrator/systems/, read
through importlib.resources (orchestrator.project.packaged_files). The repository keeps ssp/ at the top
level, where the .ssd files reference ../build/fmus/."""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["fmus", "fmus.*", "orchestrator", "orchestrator.*"]),
              "orchestrator.systems", "orchestrator.systems.parameters", "orchestrator.systems.sweeps"],
    package_dir={"orchestrator.systems": "ssp"},  # and so its subfolders
    package_data={"orchestrator.systems": ["*.ssd"], "orchestrator.systems.parameters": ["*.ssv"],
                  "orchestrator.systems.sweeps": ["*.toml"]},
)
