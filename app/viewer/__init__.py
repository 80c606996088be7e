"""Browser 3D pose planner (viser), driven directly by ``hydm_core``.

Units: ``state`` (pure logic, no viser), ``scene`` (3D nodes), ``gui`` (panels),
``controller`` (glue), ``plans`` (the Poses & plans panel's logic on the shared
store), ``presets`` (the presets file), ``run`` (start/stop).
See ``docs/viewer.md``.
"""
