"""Time-step study of the occupant manoeuvres (docs/occupant_scenarios.md "Time step"): peak excursions
[mm] of braking and lane change, passive and active, at dt = 0.25, 0.5 (default) and 1 ms (RK4).

Usage: python scripts/occupant_dt_study.py     (prints the table; ``ephc docs --all`` writes it into the page,
``ephc docs --check --all`` compares; the table itself is ``ephc.docs_values.occupant_dt_table``)
"""

from ephc import docs_values

if __name__ == "__main__":
    print(docs_values.occupant_dt_table(), end="")
