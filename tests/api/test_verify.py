"""/v1/verify: the paper's §3.5 check, the same figures as the CLI."""

from conftest import MAX_VERIFY_SAMPLES, ROBOT, assert_problem

from hydm_core import verify


def test_verify_reports_the_same_figures_as_the_core_check(client):
    body = client.post("/v1/verify", json={"samples": 2000, "seed": 7}).json()
    report = verify(ROBOT, samples=2000, seed=7)
    assert body["samples"] == 2000 and body["seed"] == 7
    assert body["failures"] == report.failures == 0
    assert body["max_joint_error_rad"] == report.max_joint_error_rad
    assert body["paper_solver_failures"] == report.paper_solver_failures
    assert body["report"].splitlines()[0] == report.as_text().splitlines()[0]


def test_verify_refuses_more_samples_than_the_cap(client):
    problem = assert_problem(client.post("/v1/verify", json={"samples": MAX_VERIFY_SAMPLES + 1}), 422)
    assert problem["errors"][0]["loc"] == ["body", "samples"]
    assert str(MAX_VERIFY_SAMPLES) in problem["detail"]


def test_verify_refuses_zero_and_non_integer_samples(client):
    for samples in (0, 1.5, "10", None):
        problem = assert_problem(client.post("/v1/verify", json={"samples": samples}), 422)
        assert problem["errors"][0]["loc"] == ["body", "samples"]
