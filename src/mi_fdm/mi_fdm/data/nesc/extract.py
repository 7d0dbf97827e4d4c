"""Rebuild the NESC extracts in this folder from a local clone of nasa/simupy-flight.

Run: python extract.py <git-dir of nasa/simupy-flight> [commit]
Keeps time, altitude, 3-2-1 Euler angles and inertial body rates of every tool of atmospheric
check cases 1-3 every 0.5 s, in SI metres and degrees (README.md names the source).
"""

import csv
import io
import subprocess
import sys
from pathlib import Path

CASES = {
    1: 'Atmos_01_DroppedSphere',
    2: 'Atmos_02_TumblingBrickNoDamping',
    3: 'Atmos_03_TumblingBrickDamping',
}
COLUMNS = (  # ours <- NESC column
    ('altitude_m', 'altitudeMsl_ft'),
    ('phi_deg', 'eulerAngle_deg_Roll'), ('theta_deg', 'eulerAngle_deg_Pitch'),
    ('psi_deg', 'eulerAngle_deg_Yaw'),
    ('p_deg_s', 'bodyAngularRateWrtEi_deg_s_Roll'),
    ('q_deg_s', 'bodyAngularRateWrtEi_deg_s_Pitch'),
    ('r_deg_s', 'bodyAngularRateWrtEi_deg_s_Yaw'),
)
FOOT = 0.3048  # [m]
PERIOD = 0.5  # [s]


def main() -> None:
    git_dir, commit = sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else 'HEAD'
    here = Path(__file__).parent
    for case, folder in CASES.items():
        base = f'NESC_data/Atmospheric_checkcases/{folder}'
        names = subprocess.run(['git', f'--git-dir={git_dir}', 'ls-tree', '--name-only',
                                commit, base + '/'], check=True, capture_output=True,
                               text=True).stdout.split()
        rows = []
        for name in sorted(names):
            tool = Path(name).stem.rsplit('_', 1)[1]
            text = subprocess.run(['git', f'--git-dir={git_dir}', 'show', f'{commit}:{name}'],
                                  check=True, capture_output=True, text=True).stdout
            for record in csv.DictReader(io.StringIO(text)):
                t = float(record['time'])
                k = round(t / PERIOD)
                if abs(t - k * PERIOD) > 1e-6 or t > 30.0 + 1e-6:
                    continue
                values = []
                for ours, theirs in COLUMNS:
                    raw = record.get(theirs, '')
                    value = float(raw) if raw not in ('', None) else float('nan')
                    values.append(value * FOOT if ours == 'altitude_m' else value)
                rows.append([tool, f'{k * PERIOD:.1f}'] + [f'{v:.9g}' for v in values])
        with open(here / f'atmos_{case:02d}.csv', 'w', newline='') as f:
            writer = csv.writer(f, lineterminator='\n')
            writer.writerow(['tool', 'time_s'] + [ours for ours, _ in COLUMNS])
            writer.writerows(rows)


if __name__ == '__main__':
    main()
