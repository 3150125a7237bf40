import csv
import io

import numpy as np
import pytest
import trimesh

from backend.fabrication import BOM_COLUMNS, MassProperties, bill_of_materials
from backend.fabrication._mass import combine, mesh_mass


def test_combine_two_point_masses_by_hand():
    a = MassProperties(1.0, np.zeros(3), np.zeros((3, 3)))
    b = MassProperties(3.0, np.array([2.0, 0.0, 0.0]), np.eye(3) * 0.5)
    c = combine([a, b])
    assert c.mass_kg == 4.0
    np.testing.assert_allclose(c.com_m, [1.5, 0, 0])
    # Parallel axis: 1 kg at 1.5 m and 3 kg at 0.5 m from the COM, about y and z: 2.25 + 0.75.
    np.testing.assert_allclose(c.inertia_kg_m2, np.diag([0.5, 3.5, 3.5]))
    assert combine([]).mass_kg == 0.0


def test_mesh_mass_is_the_box_formula_at_the_printed_density():
    box = trimesh.creation.box((0.01, 0.02, 0.03))
    mp = mesh_mass(box)
    # V = 6 cm³, A = 22 cm²: shell 0.8 * 22 * 0.125 = 2.2 cm³ + infill 1.2 cm³ of PLA.
    m = 1240.0 * (0.2 * 6e-6 + 0.8 * 22e-4 * 0.00125)
    assert mp.mass_kg == pytest.approx(m)
    np.testing.assert_allclose(
        mp.inertia_kg_m2,
        m / 12 * np.diag([0.02**2 + 0.03**2, 0.01**2 + 0.03**2, 0.01**2 + 0.02**2]),
        rtol=1e-9,
        atol=1e-15,
    )
    assert box.density == 1.0  # the caller's mesh is untouched


@pytest.mark.parametrize(
    ("radial", "lateral", "pla_g", "dollars"),
    [(7, 8, 223, 578), (10, 0, 219, 406), (1, 8, 99, 370), (5, 5, 103, 404), (7, 8, 245, 579)],
)
def test_bom_goldens_from_the_paper(radial, lateral, pla_g, dollars):
    bom = bill_of_materials(n_radial=radial, n_lateral=lateral, pla_g=pla_g)
    assert round(bom.total_usd) == dollars


def test_bom_csv_has_the_exact_columns_part_numbers_and_a_total_row():
    bom = bill_of_materials(n_radial=7, n_lateral=8, pla_g=223)
    rows = list(csv.reader(io.StringIO(bom.to_csv())))
    assert tuple(rows[0]) == BOM_COLUMNS == ("item", "unit_usd", "quantity", "cost_usd")
    body, total = rows[1:-1], rows[-1]
    assert total[0] == "total" and float(total[3]) == pytest.approx(578.22)
    assert sum(float(r[3]) for r in body) == pytest.approx(float(total[3]))
    items = {r[0].split()[0]: r for r in body}
    for pn, qty in [
        ("XL330-M288-T", 15),
        ("FPX330-H101", 15),
        ("FPX330-S102", 7),
        ("FPX330-S101", 8),
        ("U2D2", 1),
        ("M3", 180),
        ("PLA", 223),
    ]:
        assert float(items[pn][2]) == qty, pn
    assert any("U2D2 Power Hub" in r[0] for r in body)
    cable = next(r for r in body if "Cable-X3P" in r[0])
    assert float(cable[1]) == 0.0 and float(cable[2]) == 15
    for r in body:
        assert float(r[3]) == pytest.approx(round(float(r[1]) * float(r[2]), 2), abs=0.006)
    md = bom.to_markdown()
    assert "| **Total** |" in md and "578.22" in md and "incl." in md


def test_bom_rejects_negative_counts():
    with pytest.raises(ValueError, match="≥ 0"):
        bill_of_materials(n_radial=-1, n_lateral=0, pla_g=1.0)
