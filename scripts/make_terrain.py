"""Write the pit's heightfield and every terrain-derived number into models/scene.xml.

selfrescue_mj.core.terrain.pit_height is the single source of the profile: this script samples it
into the hfield's ``elevation`` attribute and writes the layout of assets.pit_layout (hfield
size, end and side walls, goal gate, side camera, home keyframe, statistic) and the timestep
decision_period(S) / N_SUBSTEPS, all at S = terrain.DEFAULT_SCALE, so the scene opens on its own
in MuJoCo's viewer. Comments and layout of the file are kept. Run it after editing terrain.py:

    python scripts/make_terrain.py          # rewrite models/scene.xml
    python scripts/make_terrain.py --check  # exit 1 if models/scene.xml is stale
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET

import mujoco

from selfrescue_mj.core import terrain
from selfrescue_mj.envs import assets
from selfrescue_mj.envs.pit_escape import N_SUBSTEPS


def _format(values) -> str:
    """Space-separated numbers, 10 significant digits (plenty for metres and normalised heights)."""
    return " ".join(f"{float(v):.10g}" for v in values)


def _rover_pose() -> tuple[float, list[float]]:
    """The chassis origin's height above flat ground at qpos0 in rover.xml, and its joints' qpos0."""
    rover = mujoco.MjModel.from_xml_path(str(assets.model_path(assets.ROVER)))
    return float(rover.body("chassis").pos[2]), [float(q) for q in rover.qpos0[7:]]


def scene_text() -> str:
    """models/scene.xml as it should read, with every terrain-derived attribute filled in."""
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    tree = ET.parse(assets.model_path(assets.SCENE), parser)
    root = tree.getroot()
    layout = assets.pit_layout(terrain.DEFAULT_SCALE, *_rover_pose())
    layout["hfield/pit"].update(
        nrow=[terrain.PIT_NROW], ncol=[terrain.PIT_NCOL],
        # Rows are identical (the profile is extruded across the track), so MuJoCo's flipped row
        # order does not matter.
        elevation=list(terrain.pit_elevation()) * terrain.PIT_NROW,
    )
    for key, attributes in layout.items():
        tag, name = key.split("/")
        element = root.find(f".//{tag}") if tag == "statistic" else root.find(f".//{tag}[@name='{name}']")
        if element is None:
            raise SystemExit(f"scene.xml has no <{tag} name='{name}'>")
        for attribute, values in attributes.items():
            text = _format(values)
            if attribute in ("nrow", "ncol"):
                text = str(int(values[0]))
            element.set(attribute, text)
    root.find("option").set("timestep", _format([terrain.decision_period(terrain.DEFAULT_SCALE) / N_SUBSTEPS]))
    return ET.tostring(root, encoding="unicode") + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check that models/scene.xml is up to date")
    args = parser.parse_args(argv)
    path = assets.model_path(assets.SCENE)
    text = scene_text()
    if args.check:
        stale = path.read_text() != text
        print(f"{path} is {'stale: run scripts/make_terrain.py' if stale else 'up to date'}")
        return 1 if stale else 0
    path.write_text(text)
    print(f"wrote {path}: {terrain.PIT_NCOL} x {terrain.PIT_NROW} heightfield at S = {terrain.DEFAULT_SCALE} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
