"""The rosbags typestore of a ROS 2 distro with our avatarpose_msgs (and ROS4HRI's hri_msgs) types registered
at run time.

The .msg files in `msg_defs/avatarpose_msgs/msg` are the only definition of our message layouts: they are
parsed here with rosbags' `get_types_from_msg`, so a field added to a .msg file is serialised everywhere
without any generated code to regenerate.
"""

from __future__ import annotations

import logging
import math
import os
import sys
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg
from rosbags.typesys import get_typestore as _rosbags_typestore
from rosbags.typesys.store import Typestore

from .errors import RosMsgError

log = logging.getLogger(__name__)

PACKAGE = "avatarpose_msgs"
MESSAGE_NAMES = ("SMPLPerson", "SMPLPersonArray", "PersonKeypoints2D", "PersonKeypoints2DArray")

SMPL_PERSON = f"{PACKAGE}/msg/SMPLPerson"
SMPL_PERSON_ARRAY = f"{PACKAGE}/msg/SMPLPersonArray"
PERSON_KEYPOINTS_2D = f"{PACKAGE}/msg/PersonKeypoints2D"
PERSON_KEYPOINTS_2D_ARRAY = f"{PACKAGE}/msg/PersonKeypoints2DArray"

DISTROS = {
    "humble": Stores.ROS2_HUMBLE,
    "iron": Stores.ROS2_IRON,
    "jazzy": Stores.ROS2_JAZZY,
    "kilted": Stores.ROS2_KILTED,
}

_MSG_DEFS = Path(__file__).resolve().parents[2] / "msg_defs"
_SOURCE_TREE_MSG_DIR = _MSG_DEFS / PACKAGE / "msg"

#: ROS4HRI's hri_msgs (REP-155 body detectors): the messages we decode, from msg_defs/hri_msgs (verbatim
#: copies, see its NOTICE) unless a real hri_msgs is installed. Pip and colcon install our copies under
#: share/avatarpose_ros/hri_msgs/msg, never as share/hri_msgs, so they cannot shadow the real package.
HRI_PACKAGE = "hri_msgs"
HRI_MESSAGE_NAMES = ("NormalizedPointOfInterest2D", "Skeleton2D", "IdsList")
HRI_SKELETON_2D = f"{HRI_PACKAGE}/msg/Skeleton2D"
HRI_IDS_LIST = f"{HRI_PACKAGE}/msg/IdsList"
HRI_COPY_SHARE = Path("share") / "avatarpose_ros" / HRI_PACKAGE / "msg"
_SOURCE_TREE_HRI_DIR = _MSG_DEFS / HRI_PACKAGE / "msg"


def _ament_prefixes() -> list[Path]:
    return [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]


def msg_search_path(package: str = PACKAGE) -> list[Path]:
    """Directories that may hold the .msg files of `package` (ours or hri_msgs), in the order tried.

    avatarpose_msgs: an installed ROS package wins (AMENT_PREFIX_PATH entries' share/avatarpose_msgs/msg),
    then the copy `pip install` puts under sys.prefix, then the source tree this module lives in.
    hri_msgs: a real installed hri_msgs first, then our copies (colcon install, pip install, source tree).
    """
    if package == HRI_PACKAGE:
        real = [p / "share" / HRI_PACKAGE / "msg" for p in _ament_prefixes()]
        copies = [p / HRI_COPY_SHARE for p in _ament_prefixes()]
        return [*real, *copies, Path(sys.prefix) / HRI_COPY_SHARE, _SOURCE_TREE_HRI_DIR]
    ament = [p / "share" / PACKAGE / "msg" for p in _ament_prefixes()]
    return [*ament, Path(sys.prefix) / "share" / PACKAGE / "msg", _SOURCE_TREE_MSG_DIR]


def _message_names(package: str) -> tuple[str, ...]:
    return HRI_MESSAGE_NAMES if package == HRI_PACKAGE else MESSAGE_NAMES


def find_msg_dir(package: str = PACKAGE) -> Path:
    """The first directory of `msg_search_path(package)` that holds all its .msg files we use.

    Raises:
        RosMsgError: none does; the message lists every place searched.
    """
    searched = msg_search_path(package)
    names = _message_names(package)
    for candidate in searched:
        if all((candidate / f"{name}.msg").is_file() for name in names):
            return candidate
    wanted = ", ".join(f"{n}.msg" for n in names)
    places = "\n  ".join(str(p) for p in searched)
    raise RosMsgError(f"{package} message definitions ({wanted}) not found; searched:\n  {places}")


def read_msg_types(msg_dir: Path, package: str = PACKAGE) -> dict:
    """Parse the .msg files of `package` in `msg_dir` into rosbags field definitions (a Typesdict).

    Raises:
        RosMsgError: a file is missing or does not parse; names the file.
    """
    types: dict = {}
    for name in _message_names(package):
        path = msg_dir / f"{name}.msg"
        try:
            text = path.read_text(encoding="utf-8")
            parsed = get_types_from_msg(text, f"{package}/msg/{name}")
        except OSError as exc:
            raise RosMsgError(f"cannot read message definition {path}: {exc}") from exc
        except Exception as exc:  # rosbags raises TypesysError or parser errors
            raise RosMsgError(f"message definition {path} does not parse: {exc}") from exc
        _check_definition(path, parsed)
        types.update(parsed)
    return types


def _check_definition(path: Path, parsed: dict) -> None:
    """Every message of ours has fields and finite constants: an empty or NaN one is a damaged file."""
    for msgtype, (constants, fields) in parsed.items():
        if not fields:
            raise RosMsgError(f"message definition {path}: {msgtype} defines no fields (an empty or damaged file)")
        for const_name, const_type, value in constants:
            if const_type.startswith("float") and not math.isfinite(float(value)):
                raise RosMsgError(f"message definition {path}: constant {const_name} is {value}, not a finite number")


@lru_cache(maxsize=None)
def get_typestore(distro: str = "humble") -> Typestore:
    """The typestore of ROS 2 `distro` (humble, iron, jazzy, kilted) plus our types and hri_msgs', cached per
    distro.

    The returned store is shared: register further types in a copy of your own, not in it.

    Raises:
        RosMsgError: unknown distro, or our .msg files not found / not parsable.
    """
    if distro not in DISTROS:
        raise RosMsgError(f"unknown ROS 2 distro {distro!r}; choose one of {', '.join(DISTROS)}")
    store = _rosbags_typestore(DISTROS[distro])
    for package in (PACKAGE, HRI_PACKAGE):
        msg_dir = find_msg_dir(package)
        store.register(read_msg_types(msg_dir, package))
        log.debug("typestore %s: registered %s types from %s", distro, package, msg_dir)
    return store
