"""Flatland, the open-ended ALife world of the paper's §8 (spec: /work/shared/specs/flatland.md).

`config` holds the constants, species and port names (no heavy imports, for the scape registry);
`world` the rules over plain-number state with pymunk holding the geometry; `rays` and `brains`
the compiled sensing and thinking passes; `policies` simple scripted controllers; `gym_env` the
Gymnasium environment "dxnn/Flatland-v0" (imports gymnasium); `render` replays as animated GIFs
(imports Pillow). Nothing is imported here, so importing the package costs nothing.
"""
