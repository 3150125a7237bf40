"""``morpho studio``: refuses unsafe or impossible launches with one line and exit 2."""

import pytest

from app.cli import main
from app.launcher import LaunchConfig, LaunchError, check_launch, is_loopback


@pytest.mark.parametrize("host", ["127.0.0.1", "127.3.4.5", "::1", "localhost"])
def test_loopback_hosts(host):
    assert is_loopback(host)


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.4", "::", "example.org", ""])
def test_other_hosts_are_not_loopback(host):
    assert not is_loopback(host)


def test_exposed_host_needs_a_token(monkeypatch, capsys):
    monkeypatch.delenv("MORPHO_TOKEN", raising=False)
    assert main(["studio", "--host", "0.0.0.0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--token" in err and "0.0.0.0" in err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--port", "0"], "--port must be in [1, 65535], got 0"),
        (["--api-port", "70000"], "--api-port must be in [1, 65535], got 70000"),
        (["--port", "9000", "--api-port", "9000"], "must differ"),
    ],
)
def test_bad_ports_are_refused(argv, needle, capsys):
    assert main(["studio", *argv]) == 2
    assert needle in capsys.readouterr().err


def test_the_token_falls_back_to_the_environment(monkeypatch):
    from app.cli import build_parser
    from app.commands.studio import launch_config

    monkeypatch.setenv("MORPHO_TOKEN", "from-env")
    args = build_parser().parse_args(["studio", "--host", "0.0.0.0", "--port", "9001"])
    cfg = launch_config(args)
    assert (cfg.host, cfg.port, cfg.api_port, cfg.token) == ("0.0.0.0", 9001, 8000, "from-env")
    check_launch(cfg)
    args = build_parser().parse_args(["studio", "--token", "flag"])
    assert launch_config(args).token == "flag"


def test_the_studio_runs_a_worker_unless_told_not_to():
    from app.cli import build_parser
    from app.commands.studio import launch_config

    cfg = launch_config(build_parser().parse_args(["studio"]))
    assert (cfg.worker, cfg.jobs) == (True, None)
    cfg = launch_config(build_parser().parse_args(["studio", "--no-worker", "--store", "x/jobs.sqlite"]))
    assert (cfg.worker, cfg.jobs) == (False, "x/jobs.sqlite")


def test_a_token_allows_an_exposed_host():
    check_launch(LaunchConfig(host="0.0.0.0", token="s3cret"))
    with pytest.raises(LaunchError, match="--token"):
        check_launch(LaunchConfig(host="10.0.0.2", token=""))


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_launch_serves_the_api_and_the_studio_behind_one_token():
    import httpx2 as httpx

    from app.launcher import launch
    from backend.service import DesignService, ServiceConfig

    cfg = LaunchConfig(port=_free_port(), api_port=_free_port(), token="tok")
    running = launch(cfg, service=DesignService(ServiceConfig(resolution=32)))
    try:
        assert running.api_url == f"http://127.0.0.1:{cfg.api_port}"
        assert httpx.get(f"{running.api_url}/api/health").status_code == 401
        r = httpx.get(f"{running.api_url}/api/health", headers={"x-morpho-token": "tok"})
        assert r.status_code == 200 and r.json()["status"] == "ok"
        assert httpx.get(f"{running.api_url}/docs").status_code == 200
        page = httpx.get(running.studio_url)
        assert page.status_code == 200 and "<html" in page.text[:200].lower()
        assert running.studio.config.token == "tok"
    finally:
        running.stop()
    assert not running.api_thread.is_alive()


def test_a_busy_api_port_is_a_clear_launch_error():
    import socket

    from app.launcher import launch
    from backend.service import DesignService

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        with pytest.raises(LaunchError, match=rf"could not listen on 127.0.0.1:{busy}.*--api-port"):
            launch(LaunchConfig(port=_free_port(), api_port=busy), service=DesignService())
