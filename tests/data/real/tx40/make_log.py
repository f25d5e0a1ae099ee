"""How dynamic.csv was made from FIGAROH's published TX40 files (README.md beside this file).

    python make_log.py CURR_DATA.csv POS_READ_DATA.csv > dynamic.csv

The published files hold 45 000 samples at 5 kHz (FIGAROH's example: ts = 0.2 ms, no time
column) of the six motors: ``pos_read_data.csv`` the motor positions [rad, motor side],
``curr_data.csv`` the motor torques [N·m, motor side]. The joint quantities follow FIGAROH's
example (examples/staubli_TX40/utils/staubli_tx40_tools.py) exactly: the reduction matrix
R = diag(N) with R[5, 4] = N_6 (the wrist's coupling: motor 6 turns with joints 5 and 6),
q = R⁻¹ q_m with the offsets −π/2 (joint 2) and +π/2 (joint 3); τ = Rᵀ τ_m. Kept: every
fifth sample (a 1 kHz log, as a 1 kHz logger would have sampled it: no filter) of
t = 0 … 7.8 s (the motion ends at 7.5 s).
"""

import math
import sys

import numpy as np

#: FIGAROH's TX40_config.yaml: reduction_ratio (joint 4's drive counts the other way)
N = np.array([32.0, 32.0, 45.0, -48.0, 45.0, 32.0])
TS, EVERY, END = 0.2e-3, 5, 7.8


def main(curr: str, pos: str) -> None:
    tau_m = np.loadtxt(curr, delimiter=",", skiprows=1)
    q_m = np.loadtxt(pos, delimiter=",", skiprows=1)
    R = np.diag(N)
    R[5, 4] = N[5]
    q = np.linalg.solve(R, q_m.T).T
    q[:, 1] -= math.pi / 2
    q[:, 2] += math.pi / 2
    tau = tau_m @ R  # τ = Rᵀ τ_m, row by row
    k = np.arange(0, q.shape[0], EVERY)
    k = k[k * TS <= END + 1e-9]
    joints = [f"joint_{i}" for i in range(1, 7)]
    print(",".join(["t", *(f"q_{j}" for j in joints), *(f"tau_{j}" for j in joints)]))
    for i in k:
        row = [f"{i * TS:.4f}", *(f"{x:.7f}" for x in q[i]), *(f"{x:.6g}" for x in tau[i])]
        print(",".join(row))


if __name__ == "__main__":
    main(*sys.argv[1:3])
