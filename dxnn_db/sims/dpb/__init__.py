"""Double pole balancing (docs/scapes.md gives every constant).

`physics` holds the compiled simulator (numba, callable from other njit code); `gym_env` wraps it as
the Gymnasium environment "dxnn/DoublePole-v0". gymnasium is deliberately not imported here, so the
physics can be used without it.
"""
