"""The viewer in a real browser: Debian's chromium, headless, through Playwright.

One live viewer and one tab per module on 127.0.0.1 (fixtures ``viewer``, ``tab``);
the tests act like an operator on the page and check what Python received.
Set ``HYDM_UPDATE_SCREENSHOT=1`` to refresh ``docs/viewer.png`` from this run.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from app.viewer.gui import TARGET_LABELS
from hydm_core import quaternion_wxyz_to_matrix

from ._png import decode_png
from .conftest import VIEWPORT, open_viewer, slider_parts, slider_value, slider_values, wait_until

pytestmark = pytest.mark.browser
DOCS_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "viewer.png"
JOINT_LABELS = [f"θ{i} [deg]" for i in range(1, 7)]


def joint_angles_shown(page) -> list[float]:
    return slider_values(page, JOINT_LABELS)


def test_page_connects_and_draws_the_arm(tab, tmp_path):
    page, _ = tab
    page.wait_for_timeout(1000)  # let the scene render
    canvas = page.locator("canvas").nth(1)  # nth(0) is a 0x0 canvas, nth(1) the 3D view
    image = decode_png(canvas.screenshot()).astype(float)
    background = image[5, image.shape[1] // 2]
    differs = float((np.abs(image - background).sum(-1) > 30).mean())
    assert image.std() > 5 and differs > 0.01, f"canvas looks blank (std {image.std():.1f}, {differs:.3%})"
    # The arm's yellow links are on screen, not only grid lines.
    yellow = (image[..., 0] > 180) & (image[..., 1] > 110) & (image[..., 1] < 200) & (image[..., 2] < 90)
    assert yellow.mean() > 0.001, "no arm-coloured pixels in the 3D view"
    toast_close = page.locator(".mantine-Notification-closeButton")  # "Software WebGL rendering detected"
    if toast_close.count():
        toast_close.first.click()
        page.wait_for_timeout(300)
    shot = tmp_path / "viewer.png"
    page.screenshot(path=str(shot))
    if os.environ.get("HYDM_UPDATE_SCREENSHOT") == "1":
        DOCS_SCREENSHOT.write_bytes(shot.read_bytes())
    assert page.external_requests == []  # offline: viser's bundled client only


def test_alpha_beta_gamma_sliders_exist_and_move_the_joints(tab, viewer):
    page, _ = tab
    for label in ("α [deg]", "β [deg]", "γ [deg]"):
        _, thumb, number = slider_parts(page, label)
        assert thumb.count() == 1 and number.count() == 1
    before = joint_angles_shown(page)
    _, thumb, number = slider_parts(page, "α [deg]")
    number.fill("25")  # the slider's number input, as an operator types it
    assert wait_until(page, lambda: viewer.controller.state.target.alpha_deg == 25.0)
    state = viewer.controller.state
    assert state.target_reachable
    expected = list(np.round(state.joints_deg, 1))
    assert wait_until(page, lambda: np.allclose(joint_angles_shown(page), expected, atol=0.051))
    assert abs(joint_angles_shown(page)[0] - before[0]) > 1.0  # α turned the arm about the vertical
    assert thumb.get_attribute("aria-valuenow") == "25"


def _project(point, camera_position, look_at, fov_y, width, height):
    """Pinhole projection of a world point [m] to CSS pixels (three.js camera, z up)."""
    C, P = np.asarray(camera_position, float), np.asarray(point, float)
    f = np.asarray(look_at, float) - C
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = P - C
    depth, t = d @ f, np.tan(fov_y / 2)
    return ((d @ r) / (depth * t * width / height) + 1) / 2 * width, (1 - (d @ u) / (depth * t)) / 2 * height


def test_gizmo_drag_reaches_python_and_the_sliders(tab, viewer):
    page, client = tab
    controller = viewer.controller
    controller.apply_preset("mid-range")
    gizmo = controller.scene.gizmo
    origin = np.array(gizmo.position)
    client.camera.position = origin + np.array([0.9, -2.2, 0.9])  # pinned view, so we can project
    client.camera.look_at = origin
    page.wait_for_timeout(500)
    cam = client.camera
    W, H = VIEWPORT["width"], VIEWPORT["height"]
    # The gizmo is oriented with the target: grab the cone of its local x arrow.
    x_axis = quaternion_wxyz_to_matrix(np.array(gizmo.wxyz))[:, 0]
    ox, oy = _project(origin, cam.position, cam.look_at, cam.fov, W, H)
    gx, gy = _project(origin + 0.9 * gizmo.scale * x_axis, cam.position, cam.look_at, cam.fov, W, H)
    direction = np.array([gx - ox, gy - oy]) / np.hypot(gx - ox, gy - oy)
    start = controller.state.target.position_mm.copy()
    page.mouse.move(gx, gy)
    page.wait_for_timeout(150)
    page.mouse.down()
    for k in range(1, 16):
        page.mouse.move(gx + direction[0] * 4 * k, gy + direction[1] * 4 * k)
        page.wait_for_timeout(20)
    page.mouse.up()
    assert wait_until(page, lambda: np.linalg.norm(controller.state.target.position_mm - start) > 10.0), (
        "the drag never reached Python"
    )
    page.wait_for_timeout(300)
    target = controller.state.target
    delta = target.position_mm - start
    assert abs(delta @ x_axis) > 0.95 * np.linalg.norm(delta)  # moved along the dragged arrow
    np.testing.assert_allclose(np.array(gizmo.position) * 1000.0, target.position_mm, atol=1e-3)
    labels = [TARGET_LABELS[f] for f in ("x_mm", "y_mm", "z_mm")]
    expected = [round(v) for v in target.position_mm]
    assert wait_until(page, lambda: slider_values(page, labels) == expected), (slider_values(page, labels), expected)


def test_tabs_share_one_target(browser, viewer, tab):
    first, _ = tab
    second, _ = open_viewer(browser, viewer)
    try:
        _, _, number = slider_parts(first, "γ [deg]")
        number.fill("-60")
        assert wait_until(first, lambda: viewer.controller.state.target.gamma_deg == -60.0)
        joints = list(np.round(viewer.controller.state.joints_deg, 1))
        # The other tab shows the same target and arm without a reload ...
        assert wait_until(second, lambda: slider_value(second, "γ [deg]") == -60.0)
        assert wait_until(second, lambda: np.allclose(joint_angles_shown(second), joints, atol=0.051))
        # ... a change there comes back to the first tab ...
        _, _, number2 = slider_parts(second, "γ [deg]")
        number2.fill("-75")
        assert wait_until(first, lambda: slider_value(first, "γ [deg]") == -75.0)
        assert viewer.controller.state.target.gamma_deg == -75.0
        # ... and a tab opened later starts from the shared target, not from defaults.
        second.close()
        third, _ = open_viewer(browser, viewer)
        try:
            assert slider_value(third, "γ [deg]") == -75.0
            joints = list(np.round(viewer.controller.state.joints_deg, 1))
            assert np.allclose(joint_angles_shown(third), joints, atol=0.051)
        finally:
            third.close()
    finally:
        if not second.is_closed():
            second.close()
