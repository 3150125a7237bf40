"""Bill of materials with the paper's unit prices (ROBOTIS US list, September 2026).

Frames are sold in sets of four; their unit price is a quarter of the set. One cable ships
with every actuator (unit price 0). Inserts: a 100-pack of M3 × 6 mm brass heat-set inserts
(5 mm OD) at $12.69, so $0.1269 each. PLA at $0.02 per gram of printed mass.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

from backend.fabrication._hardware import INSERTS_PER_ACTUATOR

PRICES_USD: dict[str, float] = {
    "XL330-M288-T Actuator": 27.49,
    "FPX330-H101 Hinge Frame with Idler": 2.82,
    "FPX330-S102 Base Frame (Radial)": 2.50,
    "FPX330-S101 Side Frame (Lateral)": 2.50,
    "Robot Cable-X3P 180 mm (included with actuator)": 0.0,
    "U2D2 USB Converter": 36.92,
    "U2D2 Power Hub Board Set": 21.85,
    "M3 Heat-Set Insert (M3 x 6 mm 5 mm OD)": 12.69 / 100,
    "PLA Filament (g)": 0.02,
}
"""Unit price per item, in BOM order."""
BOM_COLUMNS = ("item", "unit_usd", "quantity", "cost_usd")


@dataclass(frozen=True)
class BomRow:
    item: str
    unit_usd: float
    quantity: float
    cost_usd: float


@dataclass(frozen=True)
class Bom:
    rows: tuple[BomRow, ...]

    @property
    def total_usd(self) -> float:
        return round(sum(r.cost_usd for r in self.rows), 2)

    def to_csv(self) -> str:
        """CSV with columns exactly ``item,unit_usd,quantity,cost_usd``; last row ``total``."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(BOM_COLUMNS)
        for r in self.rows:
            w.writerow([r.item, f"{r.unit_usd:.4f}", _qty(r.quantity), f"{r.cost_usd:.2f}"])
        w.writerow(["total", "", "", f"{self.total_usd:.2f}"])
        return buf.getvalue()

    def to_markdown(self) -> str:
        lines = ["| Item | Unit (US$) | Quantity | Cost (US$) |", "|---|---:|---:|---:|"]
        for r in self.rows:
            unit = "incl." if r.unit_usd == 0 else f"{r.unit_usd:.2f}"
            lines.append(f"| {r.item} | {unit} | {_qty(r.quantity)} | {r.cost_usd:.2f} |")
        lines.append(f"| **Total** | | | **{self.total_usd:.2f}** (≈ ${round(self.total_usd)}) |")
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict:
        return {
            "rows": [
                {"item": r.item, "unit_usd": r.unit_usd, "quantity": r.quantity, "cost_usd": r.cost_usd}
                for r in self.rows
            ],
            "total_usd": self.total_usd,
        }


def _qty(q: float) -> str:
    return str(int(q)) if float(q).is_integer() else f"{q:.1f}"


def bill_of_materials(*, n_radial: int, n_lateral: int, pla_g: float) -> Bom:
    """The BOM of a robot with ``n_radial + n_lateral`` joints and ``pla_g`` grams of PLA."""
    if n_radial < 0 or n_lateral < 0 or pla_g < 0:
        raise ValueError("joint counts and PLA grams must be ≥ 0")
    n = n_radial + n_lateral
    qty = {
        "XL330-M288-T Actuator": n,
        "FPX330-H101 Hinge Frame with Idler": n,
        "FPX330-S102 Base Frame (Radial)": n_radial,
        "FPX330-S101 Side Frame (Lateral)": n_lateral,
        "Robot Cable-X3P 180 mm (included with actuator)": n,
        "U2D2 USB Converter": 1,
        "U2D2 Power Hub Board Set": 1,
        "M3 Heat-Set Insert (M3 x 6 mm 5 mm OD)": INSERTS_PER_ACTUATOR * n,
        "PLA Filament (g)": round(pla_g, 1),
    }
    return Bom(tuple(BomRow(k, PRICES_USD[k], q, round(PRICES_USD[k] * q, 2)) for k, q in qty.items()))
