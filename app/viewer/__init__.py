"""Browser 3D pose planner (viser), driven directly by ``hydm_core``.

Units: ``state`` (pure logic, no viser), ``scene`` (3D nodes), ``gui`` (panels),
``controller`` (glue), ``presets`` (the presets file), ``run`` (start/stop).
See ``docs/viewer.md``.
"""
