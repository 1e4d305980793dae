#!/usr/bin/env python3
"""A foreign-language estimator speaking the pipeline's wire ABI (iceoryx2 0.10 Python bindings).

Plumbing demonstration, not an estimation algorithm: it answers every radar sample with the
measured position ("echo", wire algorithm code 0). It shows that the monitor measures any process
that speaks the ABI exactly like the Rust estimators: it learns the name and algorithm from the
payload. The ABI and the service settings come from ycoo_wire.py beside this file (it loads
ycoo_wire.json, generated from the wire crate by `pipeline-tool python-abi`); the ports and the wait loop from ycoo_peer.py.

    pip install iceoryx2==0.10.0
    python3 launch/abi_echo_estimator.py --run-id R [--name py-echo]
"""

import argparse
import os
import sys

import iceoryx2 as iox2

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ycoo_peer import EstimatorPorts  # noqa: E402
from ycoo_wire import COASTING, MEASUREMENT_USED, RADAR_VALID  # noqa: E402


def echo(r, e) -> None:
    """The estimate is the measurement (NaN for a dropout)."""
    valid = r.flags & RADAR_VALID != 0
    e.status = MEASUREMENT_USED if valid else COASTING
    e.x_m, e.y_m = (r.x_m, r.y_m) if valid else (float("nan"), float("nan"))
    e.v_mps = e.psi_rad = float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-id", required=True, help="the pipeline's run id")
    ap.add_argument("--name", default="py-echo", help="estimator name on the wire (1-32 bytes)")
    args = ap.parse_args()
    try:
        ports = EstimatorPorts(iox2, args.run_id, args.name)
    except ValueError as err:
        print(f"abi_echo_estimator: --name: {err}", file=sys.stderr)
        return 2
    answered = ports.serve(echo)
    print(f"{args.name}: stopping: {answered} estimates published", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
