"""The canonical arm fingerprint (:attr:`mmm.Arm.hash`): a function of the parsed model only.

Unchanged by comments, whitespace, attribute and element order, and URDF-inline versus sidecar
annotations; changed by a 1 % change of any inertia, mass, length or annotation."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from lxml import etree

import mmm
from mmm.kinematics.fingerprint import canonical_model

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "urdf" / "paper_4dof.urdf"
SIDECAR = ROOT / "urdf" / "paper_4dof.toml"
XML = PAPER.read_text()
REFERENCE = mmm.load(PAPER).hash


def _reorder(xml: str) -> str:
    """Every <joint> before every <link> (URDF element order does not matter), attributes
    reversed, materials last."""
    root = etree.fromstring(xml.encode())
    kids = list(root)
    for k in kids:
        root.remove(k)
    order = {"joint": 0, "link": 1}
    for k in sorted(kids, key=lambda e: order.get(str(e.tag), 2)):
        for el in k.iter():
            items = list(el.attrib.items())
            el.attrib.clear()
            for key, val in reversed(items):
                el.set(key, val)
        root.append(k)
    return etree.tostring(root).decode()


SAME = {
    "comment": XML.replace("<robot", "<!-- a comment -->\n<robot").replace(
        "</robot>", "<!-- another --></robot>"
    ),
    "trailing newlines": XML + "\n\n\n",
    "indentation": re.sub(r"\n\s+", "\n", XML),
    "tabs and CRLF": XML.replace("  ", "\t").replace("\n", "\r\n"),
    "number spelling": XML.replace('EI="4.725"', 'EI="4.7250"').replace(
        'xyz="0.5 0 0"', 'xyz="5e-1 0.0 0"'
    ),
    "element and attribute order": _reorder(XML),
}


@pytest.mark.parametrize("variant", sorted(SAME))
def test_unchanged_by_the_way_the_urdf_is_written(variant):
    assert mmm.load(SAME[variant]).hash == REFERENCE


def test_sidecar_gives_the_same_fingerprint_as_inline_annotations(tmp_path):
    plain = re.sub(r"<mmm:[^>]*/>", "", XML)
    assert "<mmm:" not in plain
    assert mmm.load(plain, annotations=SIDECAR).hash == REFERENCE
    # and the sidecar's own comments and spacing do not count either
    side = tmp_path / "arm.toml"
    side.write_text("# hello\n\n" + SIDECAR.read_text().replace(" = ", "=") + "\n# bye\n")
    assert mmm.load(plain, annotations=side).hash == REFERENCE


def _numeric_attributes() -> list[tuple[str, int, str, int]]:
    """(element path, occurrence, attribute, index in a vector) of every non-zero number
    under <inertial> and <origin>/<axis>/<limit> of joints, and of the <mmm:flexible> EI."""
    root = etree.fromstring(XML.encode())
    out = []
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        parent = el.getparent()
        ptag = parent.tag if parent is not None else ""
        in_inertial = ptag == "inertial"
        in_joint = ptag == "joint" and el.tag in ("origin", "limit")
        if not (in_inertial or in_joint):
            continue
        for attr, val in el.attrib.items():
            for k, x in enumerate(val.split()):
                if float(x) != 0.0 and attr != "effort":
                    out.append((root.getroottree().getpath(el), 0, attr, k))
    return out


CHANGES = _numeric_attributes()


def _scaled(path: str, attr: str, k: int, factor: float, xml: str = XML) -> str:
    root = etree.fromstring(xml.encode())
    (el,) = root.getroottree().xpath(path)
    parts = el.get(attr).split()
    parts[k] = repr(float(parts[k]) * factor)
    el.set(attr, " ".join(parts))
    return etree.tostring(root).decode()


def test_the_table_of_changes_covers_masses_inertias_and_lengths():
    attrs = {a for _, _, a, _ in CHANGES}
    assert {"value", "ixx", "iyy", "izz", "xyz", "velocity"} <= attrs
    assert len(CHANGES) > 40


@pytest.mark.parametrize(
    ("path", "occ", "attr", "k"), CHANGES, ids=[f"{p}@{a}[{k}]" for p, _, a, k in CHANGES]
)
def test_changed_by_one_percent_of_any_inertia_mass_or_length(path, occ, attr, k):
    try:
        assert mmm.load(_scaled(path, attr, k, 1.01)).hash != REFERENCE
    except mmm.AnnotationError as exc:
        # a flexible link 1 % longer disagrees with its rho_A (mass / length within 1 %):
        # compare without rho_A, which is then derived from the URDF mass
        assert "rho_A" in str(exc)
        base = XML.replace(' rho_A="0.243"', "")
        assert mmm.load(_scaled(path, attr, k, 1.01, base)).hash != mmm.load(base).hash


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ('EI="4.725"', 'EI="4.77225"'),
        ('damping="0.02"', 'damping="0.0202"'),
        ('modes="2"', 'modes="3"'),
        ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 -1"/>'),
    ],
)
def test_annotations_and_axes_count(old, new):
    xml = XML.replace(old, new, 1)
    assert xml != XML
    assert mmm.load(xml).hash != REFERENCE


def test_canonical_model_is_name_keyed_and_has_the_physics():
    c = canonical_model(mmm.load(PAPER).description)
    assert {"joint1", "joint2", "joint3", "joint4"} <= set(c["joints"])
    assert [f["link"] for f in c["flexible"]] == ["link1", "link2"]
    assert c["flexible"][0]["EI"] == "4.725"
    assert c["joints"]["joint1"]["inertia"]["m"] != "0"
