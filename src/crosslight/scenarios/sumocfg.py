"""Reading a SUMO configuration (``.sumocfg``): its options and the files it names.

RESCO's maps are found through theirs; a configuration given as ``--scenario`` is answered
with the network and routes it names.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path


def read_sumocfg(config: Path) -> dict[str, str]:
    """Each option of ``config`` by its element's tag (``net-file``, ``route-files``,
    ``begin``, ...): its ``value``. ``OSError`` or ``ET.ParseError`` when it cannot be read."""
    root = ET.parse(config).getroot()
    options: dict[str, str] = {}
    for elem in root.iter():
        value = elem.get("value")
        if value is not None:
            options.setdefault(elem.tag, value)  # the first, as ``root.find`` would
    return options


def listed_files(config: Path, value: str) -> tuple[Path, ...]:
    """The files of a comma-separated option, relative to ``config``'s folder as SUMO reads
    them."""
    return tuple(config.parent / part.strip() for part in value.split(",") if part.strip())
