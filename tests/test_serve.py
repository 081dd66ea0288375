"""``ehsa serve``: the explorer, through its HTTP API and in a real browser.

The server runs as the command a user starts (``ehsa serve … --port 0``), on 127.0.0.1,
over a folder holding a scenario with a tabulated command, a sweep and an
identification; it stops by itself (``--stop-after``) should a test run die. The browser
tests drive the distribution's headless Chromium through selenium and its chromedriver
(``.ci/run`` installs them when missing); they skip, saying why, only where there is none.
"""

import http.client
import json
import os
import shutil
import socket
import struct
import subprocess
import sys
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import ehsa
from ehsa.blocks import FRICTION_LAWS
from ehsa.metrics import METRICS
from ehsa.result import TRACES
from ehsa.scenario import key_unit, parse_override
from ehsa.scenario.describe import key_infos, plain_text
from ehsa.sweep import read_traces

ROOT = Path(__file__).resolve().parents[1]
EHSA = str(Path(sys.executable).with_name("ehsa"))
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
CHROMEDRIVER = shutil.which("chromedriver")

SWEEP = """\
scenario = "pcarg2"
seed = 3
samples = 2
metrics = ["final_error", "rest_time"]
traces = {names = ["xj"], every = 50}
[parameters]
"degradation.torque_motor_loss" = [0.0, 0.2, 0.4]
"degradation.friction_growth" = [0.0, 0.5]
"servovalve.flow_gain" = {distribution = "normal", mean = 0.2, std = 0.01}
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """The served folder: a scenario with a tabulated command, a sweep, a fit."""
    root = tmp_path_factory.mktemp("served")
    (root / "cases").mkdir()
    (root / "cases" / "profile.csv").write_text("t,com\n0,0\n0.01,1e-4\n0.06,1e-4\n")
    (root / "cases" / "profile.toml").write_text('[command]\nkind = "table"\nfile = "profile.csv"\n')
    (root / "cases" / "escape.toml").write_text('[command]\nkind = "table"\nfile = "/etc/passwd"\n')
    (root / "cases" / "link.csv").symlink_to("/etc/passwd")
    outside = tmp_path_factory.mktemp("outside")
    (outside / "fit.json").write_text('{"secret": 1}')
    (root / "leak").mkdir()
    (root / "leak" / "fit.json").symlink_to(outside / "fit.json")
    (root / "damaged").mkdir()
    (root / "damaged" / "runs.parquet").write_bytes(b"PAR1 not really")
    (root / "sweep.toml").write_text(SWEEP)
    ehsa.run_sweep(ehsa.load_sweep(root / "sweep.toml"), root / "faults")
    shutil.copytree(ROOT / "examples" / "identify", root / "identify")
    ehsa.identify(root / "identify" / "fit.toml", {"optimizer.method": "local"}).write(root / "identified")
    shutil.copytree(ROOT / "examples" / "diagnose", root / "diagnose")
    ehsa.diagnose(root / "diagnose" / "diagnose.toml", {"diagnosis.pairs": False}).write(root / "diagnosed")
    # What a hostile folder holds: links that loop, a fit and kept traces with NaN in them.
    (root / "loop").mkdir()
    (root / "loop" / "a").symlink_to("b")
    (root / "loop" / "b").symlink_to("a")
    (root / "loop.toml").symlink_to("loop.toml")
    (root / "nan-fit").mkdir()
    (root / "nan-fit" / "fit.json").write_text('{"converged": true, "parameters": {"x": {"value": NaN}}}')
    (root / "nan-traces").mkdir()
    for name in ("runs.parquet", "sweep.json"):
        shutil.copy(root / "faults" / name, root / "nan-traces" / name)
    (root / "odd-manifest").mkdir()
    shutil.copy(root / "faults" / "runs.parquet", root / "odd-manifest" / "runs.parquet")
    (root / "odd-manifest" / "sweep.json").write_text('{"sweep": ["not", "a", "table"]}')
    traces = {"run": [5], "t": [[0.0, 1e-4]], "xj": [[0.0, float("nan")]]}
    pq.write_table(
        pa.table(
            {k: pa.array(v, None if k == "run" else pa.large_list(pa.float64())) for k, v in traces.items()}
        ),
        root / "nan-traces" / "traces.parquet",
    )
    return root


@pytest.fixture(scope="module")
def server(folder):
    """``ehsa serve pcomg2`` on a free port of 127.0.0.1; its URL."""
    process = subprocess.Popen(
        [EHSA, "serve", "pcomg2", "--port", "0", "--root", str(folder), "--stop-after", "300"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    line = process.stdout.readline()
    if not line.startswith("ehsa serve: http://127.0.0.1:"):
        process.kill()
        pytest.fail(f"ehsa serve did not start: {line}{process.stderr.read()}")
    yield line.split()[2]
    process.terminate()
    process.wait(10)


def request(url: str, body=None):
    """``(status, decoded JSON or bytes)`` of a GET, or of a POST of ``body`` as JSON."""
    payload = None if body is None else json.dumps(body).encode()
    try:
        headers = {"Content-Type": "application/json"} if payload is not None else {}
        with urllib.request.urlopen(urllib.request.Request(url, payload, headers), timeout=120) as answer:
            content, status, kind = answer.read(), answer.status, answer.headers["Content-Type"]
    except urllib.error.HTTPError as error:
        content, status, kind = error.read(), error.code, error.headers["Content-Type"]
    return status, json.loads(content) if kind.startswith("application/json") else content


def cli_error(*arguments: str) -> str:
    """The one line the command line prints for the same bad input."""
    done = subprocess.run([EHSA, *arguments], capture_output=True, text=True)
    assert done.returncode != 0
    return done.stderr.strip().removeprefix("ehsa: error: ")


# -- the API ---------------------------------------------------------------------------


def test_a_run_answers_what_simulate_gives(server):
    status, answer = request(
        server + "api/run", {"source": {"preset": "pcarg2"}, "overrides": {"friction.dynamic_force": "1200"}}
    )
    assert status == 200
    expected = ehsa.simulate(ehsa.load_scenario("pcarg2", {"friction.dynamic_force": 1200.0}))
    run = answer["runs"][0]
    np.testing.assert_array_equal(run["traces"]["xj"], expected.xj)
    np.testing.assert_array_equal(run["t"], expected.t)
    assert run["metrics"] == expected.metrics
    assert ehsa.load_scenario("pcarg2", {"friction.dynamic_force": 1200.0}).to_toml() == answer["toml"]


def test_a_bad_value_gets_the_command_lines_message(server):
    status, answer = request(
        server + "api/run", {"source": {"preset": "pcomg2"}, "overrides": {"solver.dt": "1e-5"}}
    )
    assert status == 422
    assert answer["error"] == cli_error("run", "pcomg2", "--set", "solver.dt=1e-5")


def test_the_controls_are_the_schemas_keys(server):
    status, answer = request(server + "api/scenario", {"source": {"preset": "pcomg2"}})
    keys = {c["key"]: c for table in answer["tables"] for c in table["keys"]}
    assert status == 200 and set(keys) == {info.key for info in key_infos()}
    assert keys["friction.static_force"]["unit"] == "N" and keys["friction.static_force"]["symbol"] == "FSJ"
    assert keys["friction.model"]["choices"] == list(FRICTION_LAWS)
    assert float(keys["command.amplitude"]["value"]) == ehsa.load_scenario("pcomg2").command.amplitude


def test_an_uploaded_scenario_runs_with_its_table_from_the_folder(server):
    text = '[command]\nkind = "table"\nfile = "cases/profile.csv"\n[friction]\nmodel = "none"\n'
    status, answer = request(server + "api/run", {"source": {"toml": text}})
    assert status == 200 and answer["runs"][0]["label"] == "none"  # the upload's friction law
    assert answer["runs"][0]["traces"]["com"][-1] == pytest.approx(1e-4)  # its table, read from the root


def test_a_file_under_the_folder_opens_with_its_table(server):
    status, answer = request(server + "api/run", {"source": {"file": "cases/profile.toml"}})
    assert status == 200
    assert answer["runs"][0]["traces"]["com"][-1] == pytest.approx(1e-4)
    # A table file given as an override is read from the served folder, not the server's own.
    overrides = {"command.kind": "table", "command.file": "cases/profile.csv"}
    status, answer = request(server + "api/run", {"source": {"preset": "pcomg2"}, "overrides": overrides})
    assert status == 200 and answer["runs"][0]["traces"]["com"][-1] == pytest.approx(1e-4)


@pytest.mark.parametrize(
    "source, overrides, named",
    [
        ({"file": "/etc/passwd"}, {}, "file = '/etc/passwd'"),
        ({"file": "../../etc/passwd"}, {}, "file = '../../etc/passwd'"),
        ({"file": "cases/escape.toml"}, {}, "command.file = '/etc/passwd'"),
        ({"toml": '[command]\nkind = "table"\nfile = "../../../etc/passwd"\n'}, {}, "command.file"),
        (
            {"preset": "pcomg2"},
            {"command.kind": "table", "command.file": "/etc/passwd"},
            "command.file = '/etc/passwd'",
        ),
        ({"preset": "pcomg2"}, {"command.kind": "table", "command.file": "cases/link.csv"}, "command.file"),
        ({"file": "cases/../../x.toml"}, {}, "file = 'cases/../../x.toml'"),
    ],
)
def test_files_outside_the_served_folder_are_refused(server, source, overrides, named):
    status, answer = request(server + "api/run", {"source": source, "overrides": overrides})
    assert status == 403
    assert answer["error"].startswith(named) and "outside the folder this explorer serves" in answer["error"]


def test_result_paths_outside_the_folder_are_refused(server):
    for path in (
        "api/sweep?path=..",
        "api/fit?path=/etc",
        "api/image?path=../x.png",
        "api/sweep?path=%2e%2e",
    ):
        status, answer = request(server + path)
        assert status == 403 and "outside the folder this explorer serves" in answer["error"], path
    status, answer = request(server + "static/..%2fcli.py")
    assert status == 404 and "no such file" in answer["error"]


def test_requests_and_runs_are_bounded(server):
    host, port = urllib.parse.urlsplit(server).netloc.split(":")
    connection = http.client.HTTPConnection(host, int(port), timeout=60)
    connection.putrequest("POST", "/api/run")
    connection.putheader("Content-Type", "application/json")
    connection.putheader("Content-Length", str(2 << 20))  # announced, never sent: refused unread
    connection.endheaders()
    answer = connection.getresponse()
    assert answer.status == 413 and "at most 1048576" in json.loads(answer.read())["error"]
    connection.close()
    long_run = {"source": {"preset": "pcomg2"}, "overrides": {"solver.duration": "100"}}
    status, answer = request(server + "api/run", long_run)
    assert status == 400 and answer["error"].startswith("solver.duration = 100: 100000000 steps")
    many_rows = {
        "source": {"preset": "pcomg2"},
        "overrides": {"solver.duration": "5", "solver.output_dt": "1e-6"},
    }
    status, answer = request(server + "api/run", many_rows)
    assert status == 400 and answer["error"].startswith("solver.output_dt = 1e-06")
    status, answer = request(server + "api/run", {"source": {"preset": "pcomg2"}, "models": ["lugre"] * 20})
    assert status == 400 and answer["error"].endswith("a list of at most 6 friction models")
    status, answer = request(server + "api/run", {"source": {"preset": "pcomg2"}, "models": [["lugre"]]})
    assert status == 400 and "is not a friction model" in answer["error"]


def test_the_sweep_and_the_fit_are_served_as_written(server, folder):
    status, sweep = request(server + "api/sweep?path=faults")
    runs = pq.read_table(folder / "faults" / "runs.parquet").to_pydict()
    assert status == 200 and sweep["columns"]["final_error"] == runs["final_error"]
    assert sweep["axes"] == ["degradation.torque_motor_loss", "degradation.friction_growth"]
    status, traces = request(server + "api/sweep/traces?path=faults&run=5")
    np.testing.assert_array_equal(traces["xj"], read_traces(folder / "faults", [5])[5]["xj"])
    status, fit = request(server + "api/fit?path=identified")
    assert fit["fit"] == json.loads((folder / "identified" / "fit.json").read_text())
    status, image = request(server + "api/image?path=" + fit["figure"])
    assert status == 200 and image[:8] == b"\x89PNG\r\n\x1a\n"
    status, found = request(server + "api/diagnosis?path=diagnosed")
    assert status == 200 and found["diagnosis"] == json.loads(
        (folder / "diagnosed" / "diagnosis.json").read_text()
    )
    status, refused = request(server + "api/diagnosis?path=identified")
    assert status == 400 and "not a diagnosis folder" in refused["error"]


def test_downloads_are_the_resolved_scenario_and_its_traces(server):
    body = {"source": {"preset": "pcomg2"}, "overrides": {"actuator.mass": "12"}}
    scenario = ehsa.load_scenario("pcomg2", {"actuator.mass": 12.0})
    status, toml = request(server + "api/download/toml", body)
    assert status == 200 and toml.decode() == scenario.to_toml()
    status, csv = request(server + "api/download/csv", body)
    header, *rows = csv.decode().splitlines()
    expected = ehsa.simulate(scenario)
    assert header.split(",") == list(expected.channels)
    np.testing.assert_array_equal(np.loadtxt(rows, delimiter=",")[:, 2], expected.xj)


def test_the_command_line_refuses_bad_options_in_one_line():
    assert cli_error("serve", "--port", "70000") == "--port = 70000: must be within 0 … 65535"
    empty_host = cli_error(
        "serve", "--host", "", "--port", "0", "--stop-after", "1"
    )  # listening, it would stop
    assert empty_host.startswith("--host = '': expected an address")
    assert cli_error("serve", "no-such-case").startswith("scenario 'no-such-case'")
    assert cli_error("serve", "--root", "/no/such/folder").startswith("--root = '/no/such/folder'")
    assert cli_error("serve", "--stop-after", "0") == "--stop-after = 0.0: must be a finite number > 0 [s]"
    assert "outside the folder this explorer serves" in cli_error("serve", "/etc/hosts", "--root", str(ROOT))


def test_the_server_stops_by_itself_after_its_idle_time(tmp_path):
    done = subprocess.run(
        [EHSA, "serve", "--port", "0", "--root", str(tmp_path), "--stop-after", "1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0 and done.stdout.startswith("ehsa serve: http://127.0.0.1:")


def listening(process: subprocess.Popen) -> str:
    """The URL a starting ``ehsa serve`` prints."""
    line = process.stdout.readline()
    if not line.startswith("ehsa serve: http://"):
        process.kill()
        pytest.fail(f"ehsa serve did not start: {line}{process.stderr.read()}")
    return line.split()[2]


def test_a_body_shorter_than_its_length_is_refused_at_once_and_the_server_stays_up(server):
    host, port = urllib.parse.urlsplit(server).netloc.split(":")
    head = (
        f"POST /api/run HTTP/1.1\r\nHost: {host}:{port}\r\nContent-Type: application/json\r\n"
        "Content-Length: 100\r\n\r\n"
    ).encode()
    for body, closes in ((b'{"source": {"preset": "pcomg2"}}', False), (b"{}", True)):
        # the client's timeout is below the server's 30 s of waiting for a request
        with socket.create_connection((host, int(port)), timeout=20) as client:
            client.sendall(head + body)
            if closes:  # sent all it will send
                client.shutdown(socket.SHUT_WR)
            answer = http.client.HTTPResponse(client)
            answer.begin()
            error = json.loads(answer.read())["error"]
        assert answer.status == 400
        assert error.startswith(f"request body: {len(body)} of the 100 bytes its Content-Length announces")
    status, start = request(server + "api/start")
    assert status == 200 and "pcomg2" in start["presets"]


def test_a_client_that_leaves_early_prints_nothing(folder):
    """A client that resets its connection while reading a large answer, or while
    sending its request line: stderr stays empty (no traceback, no error line)."""
    process = subprocess.Popen(
        [EHSA, "serve", "--port", "0", "--root", str(folder), "--stop-after", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    host, port = urllib.parse.urlsplit(listening(process)).netloc.split(":")
    # an answer of 5 MB, more than the kernel buffers (4 MB at most) hold for a slow reader
    long_run = json.dumps({"source": {"preset": "pcomg2"}, "overrides": {"solver.duration": "0.3"}}).encode()
    run = (
        f"POST /api/run HTTP/1.1\r\nHost: {host}:{port}\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(long_run)}\r\n\r\n"
    ).encode() + long_run
    for sent, reads in ((run, True), (b"GET /api/sta", False)):
        client = socket.socket()
        client.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # the answer waits for the reader
        client.settimeout(60)
        client.connect((host, int(port)))
        client.sendall(sent)
        if reads:
            assert client.recv(15, socket.MSG_WAITALL) == b"HTTP/1.0 200 OK"  # the answer has begun
        client.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))  # a reset
        client.close()
    process.wait(120)  # it stops once no answer has been under way for 2 s
    assert process.returncode == 0
    assert process.stderr.read() == ""


def test_paths_the_system_cannot_name_and_non_finite_results_are_one_line(server):
    long = "a" * 300
    for api, name in (("fit", long), ("sweep", long), ("image", long + ".png")):
        status, answer = request(server + f"api/{api}?path={name}")
        assert status == 400 and answer["error"] == (
            f"path = '{name}': not a path this system can open (File name too long)"
        ), api
    status, answer = request(server + f"api/sweep/traces?path={long}&run=1")
    assert status == 400 and answer["error"].startswith(f"path = '{long}': not a path")
    for source, overrides, key in (
        ({"file": long + ".toml"}, {}, "file"),
        ({"preset": "pcomg2"}, {"command.kind": "table", "command.file": long + ".csv"}, "command.file"),
    ):
        status, answer = request(server + "api/run", {"source": source, "overrides": overrides})
        assert status == 400 and answer["error"].startswith(f"{key} = '{long}"), key
        assert answer["error"].endswith("not a path this system can open (File name too long)")
    status, answer = request(server + "api/fit?path=loop/a")
    assert status == 400 and answer["error"] == "path = 'loop/a': a loop of symbolic links"
    status, answer = request(server + "api/run", {"source": {"file": "loop.toml"}})
    assert status == 400 and answer["error"] == "file = 'loop.toml': a loop of symbolic links"
    status, start = request(server + "api/start")  # the listing passes the loop by
    assert status == 200 and "cases/profile.toml" in start["files"] and "loop.toml" not in start["files"]

    status, answer = request(server + "api/fit?path=nan-fit")
    assert status == 400
    assert answer["error"] == "path = 'nan-fit': its fit.json holds NaN, not a JSON number (ehsa writes none)"
    status, answer = request(server + "api/sweep/traces?path=nan-traces&run=5")
    assert status == 400 and answer["error"].startswith("path = 'nan-traces': run 5's kept xj is not finite")
    status, answer = request(server + "api/sweep?path=odd-manifest")
    assert (
        status == 400 and answer["error"] == "path = 'odd-manifest': its sweep.json is not a sweep's manifest"
    )


def test_a_loopback_host_other_than_127_0_0_1_answers_the_url_it_prints():
    """``--host 127.0.0.2`` (any loopback address) answers the name it prints, its
    address and localhost, not 127.0.0.1's alone; another name never. (Tests listen on
    127.0.0.1 only: the names are checked where the server takes them from.)"""
    from ehsa.serve import answered_hosts

    hosts = answered_hosts("127.0.0.2", "127.0.0.2", 8123)
    assert hosts == {"127.0.0.2:8123", "localhost:8123"}
    assert answered_hosts("::1", "::1", 80) == {"[::1]:80", "localhost:80", "[::1]", "localhost"}


def test_the_printed_url_is_answered_and_another_host_is_not(folder):
    process = subprocess.Popen(
        [EHSA, "serve", "--host", "localhost", "--port", "0", "--root", str(folder), "--stop-after", "30"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = listening(process)
        assert url.startswith("http://localhost:")
        status, start = request(url + "api/start")
        assert status == 200 and start["root"] == str(folder.resolve())
        status, answer = raw(url, "GET", "/api/start", {"Host": "attacker.example"})
        assert status == 403 and answer["error"].startswith("Host = 'attacker.example'")
    finally:
        process.terminate()
        process.wait(10)


# -- in a browser ----------------------------------------------------------------------


#: Chromium's flags: headless, and nothing it would fetch or start on its own.
CHROMIUM_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1500,1100",
)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    if not (CHROMIUM and CHROMEDRIVER):
        pytest.skip("no Chromium with its chromedriver here (.ci/run installs them with apt-get)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={tmp_path_factory.mktemp('chromium')}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    yield driver
    driver.quit()


def wait_for(driver, script: str, timeout: float = 60):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout, poll_frequency=0.05).until(lambda d: d.execute_script(script))


def open_page(driver, url: str) -> None:
    """Load the page at ``url`` anew and wait for its first run (Chromium may answer the
    navigation while the new document is still loading, or before the old one is gone)."""
    driver.execute_script("window.replaced = true")
    driver.get(url)
    wait_for(
        driver, "return !window.replaced && document.readyState === 'complete' && window.ehsa?.runs >= 1"
    )


def set_value(driver, key: str, text: str) -> int:
    """Type ``text`` into the control of ``key``; the run count before the change."""
    runs = driver.execute_script("return window.ehsa.runs")
    field = driver.find_element("css selector", f'[data-key="{key}"]')
    driver.execute_script("arguments[0].closest('details').open = true", field)  # its table, unfolded
    field.click()
    # The whole new value at once, then the change a user makes by leaving the field: one run.
    driver.execute_script("arguments[0].value = arguments[1]", field, text)
    driver.execute_script("arguments[0].dispatchEvent(new Event('change'))", field)
    return runs


def shown_metric(driver, name: str, column: int = 1) -> str:
    return driver.find_element("css selector", f'tr[data-metric="{name}"] td:nth-child({column + 1})').text


def plotted(driver, panel: str, key: str) -> np.ndarray:
    return np.array(driver.execute_script(f"return window.ehsa.plotted[{panel!r}][{key!r}].y"))


def test_a_change_redraws_what_simulate_gives(server, browser, tmp_path):
    open_page(browser, server)
    first = ehsa.simulate(ehsa.load_scenario("pcomg2"))
    np.testing.assert_allclose(plotted(browser, "position", "xj"), first.xj * 1e3, rtol=1e-12)
    assert shown_metric(browser, "rest_time") == f"{first.metrics['rest_time']:.6g}"

    before = set_value(browser, "friction.static_force", "1700")
    wait_for(browser, f"return window.ehsa.runs > {before}")
    changed = ehsa.simulate(ehsa.load_scenario("pcomg2", {"friction.static_force": 1700.0}))
    np.testing.assert_allclose(plotted(browser, "position", "xj"), changed.xj * 1e3, rtol=1e-12)
    np.testing.assert_allclose(
        plotted(browser, "rest phase", "error"),
        changed.err[changed.t >= browser.execute_script("return window.ehsa.lastRun.zoom_start")] * 1e6,
        rtol=1e-9,
        atol=1e-9,
    )
    assert float(shown_metric(browser, "final_error")) == pytest.approx(
        changed.metrics["final_error"], rel=1e-5
    )
    points = browser.find_element("css selector", '[data-panel="position"] polyline[data-series="XJ"]')
    assert len(points.get_attribute("points").split()) == changed.t.size
    browser.save_screenshot(str(tmp_path / "explorer.png"))
    assert (tmp_path / "explorer.png").read_bytes()[:4] == b"\x89PNG"


def test_an_invalid_value_is_shown_beside_its_control_and_the_last_run_stays(server, browser):
    open_page(browser, server)
    good = plotted(browser, "position", "xj")
    set_value(browser, "controller.proportional_gain", "-1")
    shown = "document.querySelector('[data-message=\"controller.proportional_gain\"]')?.textContent"
    message = wait_for(browser, f"return {shown}?.includes('= -1') && {shown}")
    assert message == cli_error("run", "pcomg2", "--set", "controller.proportional_gain=-1")
    np.testing.assert_array_equal(plotted(browser, "position", "xj"), good)


def test_friction_models_overlay_with_their_own_metrics(server, browser):
    open_page(browser, server)
    runs = browser.execute_script("return window.ehsa.runs")
    browser.find_element("css selector", '[data-model="discontinuous"]').click()
    wait_for(browser, f"return window.ehsa.runs > {runs} && window.ehsa.lastRun.runs.length == 2")
    chattering = ehsa.simulate(ehsa.load_scenario("pcomg2", {"friction.model": "discontinuous"}))
    shown = shown_metric(browser, "velocity_reversals", column=2)
    assert shown == str(chattering.metrics["velocity_reversals"])
    np.testing.assert_allclose(
        plotted(browser, "position", "xj:discontinuous"), chattering.xj * 1e3, rtol=1e-12
    )
    np.testing.assert_allclose(plotted(browser, "forces", "fatt:discontinuous"), chattering.fatt, rtol=1e-12)
    headers = [th.text for th in browser.find_elements("css selector", "#metrics th")]
    assert headers == ["metric", "stick-slip", "discontinuous"]


def test_the_results_view_draws_the_sweep_and_a_chosen_runs_traces(server, browser, folder):
    from selenium.webdriver.support.ui import Select

    open_page(browser, server)
    browser.find_element("id", "tab-results").click()
    Select(browser.find_element("id", "folder")).select_by_value("sweep:faults")
    wait_for(browser, "return document.querySelector('[data-panel=\"map\"]') !== null")
    cells = browser.find_elements("css selector", '[data-panel="map"] rect')
    runs = pq.read_table(folder / "faults" / "runs.parquet").to_pandas()
    means = runs.groupby(["degradation.torque_motor_loss", "degradation.friction_growth"])[
        "final_error"
    ].mean()
    assert sorted(float(c.get_attribute("data-mean")) for c in cells) == pytest.approx(sorted(means))
    point = browser.find_elements("css selector", '[data-panel="scatter"] circle')[3]
    browser.execute_script("arguments[0].dispatchEvent(new MouseEvent('click'))", point)  # points overlap
    wait_for(browser, "return window.ehsa.plotted.run !== undefined")
    ok_runs = runs.run[runs.status == "ok"].tolist()
    np.testing.assert_array_equal(
        plotted(browser, "run", "xj"), read_traces(folder / "faults", [ok_runs[3]])[ok_runs[3]]["xj"]
    )

    Select(browser.find_element("id", "folder")).select_by_value("fit:identified")
    wait_for(
        browser,
        "return document.querySelector('img.figure') && document.querySelector('img.figure').naturalWidth > 0",
    )
    fit = json.loads((folder / "identified" / "fit.json").read_text())
    shown = {
        row.get_attribute("data-parameter")
        for row in browser.find_elements("css selector", "tr[data-parameter]")
    }
    assert shown == set(fit["parameters"])

    Select(browser.find_element("id", "folder")).select_by_value("diagnosis:diagnosed")
    wait_for(browser, "return document.querySelector('h2[data-verdict]') !== null")
    found = json.loads((folder / "diagnosed" / "diagnosis.json").read_text())
    verdict = browser.find_element("css selector", "h2[data-verdict]").get_attribute("data-verdict")
    faults = {
        row.get_attribute("data-fault") for row in browser.find_elements("css selector", "tr[data-fault]")
    }
    assert verdict == found["verdict"] and faults == {f["key"] for f in found["faults"]}


def test_a_new_signal_shape_starts_from_values_and_runs(server, browser):
    from selenium.webdriver.support.ui import Select

    open_page(browser, server)
    amplitude = ehsa.load_scenario("pcomg2").command.amplitude
    for shape in ("ramp", "sine", "chirp", "square", "table", "step"):  # each from the one before
        runs = browser.execute_script("return window.ehsa.runs")
        Select(browser.find_element("css selector", '[data-key="command.kind"]')).select_by_value(shape)
        wait_for(
            browser,
            f"return window.ehsa.runs > {runs} && window.ehsa.lastRun.toml.includes('kind = \"{shape}\"')",
        )
        fields = browser.find_elements("css selector", '[data-table="command"] [data-key]')
        shown = {f.get_attribute("data-key"): f.get_attribute("value") for f in fields}
        assert all(v for k, v in shown.items() if k != "command.file"), shown  # none left empty
        if "command.amplitude" in shown:
            assert float(shown["command.amplitude"]) == amplitude  # kept across the shapes
        expected = ehsa.simulate(
            ehsa.load_scenario("pcomg2", dict(parse_override(f"{k}={v}") for k, v in shown.items() if v))
        )
        np.testing.assert_allclose(plotted(browser, "position", "com"), expected.com * 1e3, rtol=1e-12)
        np.testing.assert_allclose(plotted(browser, "position", "xj"), expected.xj * 1e3, rtol=1e-12)
        assert browser.find_element("id", "error").text == ""
        if shape in ("sine", "square"):  # whole periods within the run, not a flat line
            swing = expected.com - float(shown["command.offset"])
            assert np.count_nonzero(np.diff(np.sign(swing[swing != 0]))) >= 2


def test_leaving_a_field_after_its_run_keeps_the_previous_run_to_compare(server, browser):
    from selenium.webdriver.common.keys import Keys

    open_page(browser, server)
    browser.find_element("id", "previous").click()
    field = browser.find_element("css selector", '[data-key="controller.proportional_gain"]')
    browser.execute_script("arguments[0].closest('details').open = true", field)
    field.click()
    field.send_keys(Keys.CONTROL, "a")
    field.send_keys("30")  # typed: the page runs it after a pause
    wait_for(browser, "return window.ehsa.lastRun.toml.includes('proportional_gain = 30.0')")
    browser.execute_script(  # every run the page asks for from now on
        """window.asked = [];
        const fetched = window.fetch;
        window.fetch = (url, options) => {
            if (String(url).endsWith("/api/run")) window.asked.push(JSON.parse(options.body));
            return fetched(url, options);
        };"""
    )
    field.send_keys(Keys.TAB)  # leaving the field: a change event
    asked = browser.execute_async_script(  # once a timer set on leaving has fired
        "const done = arguments[arguments.length - 1]; setTimeout(() => done(window.asked), 0);"
    )
    assert asked == []
    headers = [th.text for th in browser.find_elements("css selector", "#metrics th")]
    assert headers == ["metric", "stick-slip", "previous"]
    before = ehsa.simulate(ehsa.load_scenario("pcomg2")).metrics
    after = ehsa.simulate(ehsa.load_scenario("pcomg2", {"controller.proportional_gain": 30.0})).metrics
    assert before["rest_time"] != after["rest_time"]
    assert shown_metric(browser, "rest_time", column=1) == f"{after['rest_time']:.6g}"
    assert shown_metric(browser, "rest_time", column=2) == f"{before['rest_time']:.6g}"
    np.testing.assert_allclose(
        plotted(browser, "position", "xj:previous"), ehsa.simulate(ehsa.load_scenario("pcomg2")).xj * 1e3
    )


def labelled(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def test_the_metrics_and_the_sweeps_plots_carry_their_units(server, browser):
    from selenium.webdriver.support.ui import Select

    open_page(browser, server)
    rows = browser.find_elements("css selector", "tr[data-metric]")
    shown = {row.get_attribute("data-metric"): row.find_element("css selector", "td").text for row in rows}
    metrics = ehsa.simulate(ehsa.load_scenario("pcomg2")).metrics
    assert shown == {name: labelled(name, METRICS[name].unit) for name in metrics}

    browser.find_element("id", "tab-results").click()
    Select(browser.find_element("id", "folder")).select_by_value("sweep:faults")
    wait_for(browser, "return document.querySelector('[data-panel=\"scatter\"] circle') !== null")
    caption = "return document.querySelector('[data-panel=\"%s\"] figcaption').textContent"
    final_error = labelled("final_error", METRICS["final_error"].unit)
    loss = labelled("degradation.torque_motor_loss", key_unit("ehsa", "degradation.torque_motor_loss"))
    assert browser.execute_script(caption % "histogram") == f"histogram of {final_error}"
    axis = browser.find_elements("css selector", '[data-panel="histogram"] svg > text')
    assert final_error in [text.text for text in axis]
    assert browser.execute_script(caption % "scatter") == f"{final_error} against {loss}"
    assert browser.execute_script(caption % "map").startswith(f"mean {final_error} over {loss} (across)")
    point = browser.find_elements("css selector", '[data-panel="scatter"] circle')[0]
    browser.execute_script("arguments[0].dispatchEvent(new MouseEvent('click'))", point)
    wait_for(browser, "return document.querySelector('[data-panel=\"run\"]') !== null")
    legends = browser.find_elements("css selector", '[data-panel="run"] svg > text')
    assert labelled("xj", TRACES["xj"][0]) in [text.text for text in legends]


def test_every_label_shows_whole_and_in_plain_words(server, browser):
    from selenium.webdriver.support.ui import Select

    outside = """return [...document.querySelectorAll("svg text")].filter((t) => {
        const box = t.getBBox(), view = t.ownerSVGElement.viewBox.baseVal;
        return box.x < view.x || box.y < view.y || box.x + box.width > view.x + view.width
            || box.y + box.height > view.y + view.height; }).map((t) => t.textContent)"""
    open_page(browser, server)
    for preset in ("pcomg2", "belt-stick-slip"):  # the one the page opens with, then a bench
        runs = browser.execute_script("return window.ehsa.runs")
        if preset != "pcomg2":
            Select(browser.find_element("id", "source")).select_by_value("preset:" + preset)
            wait_for(browser, f"return window.ehsa.runs > {runs}")
        browser.execute_script("for (const d of document.querySelectorAll('details')) d.open = true")
        cut = browser.execute_script(
            """return [...document.querySelectorAll(".control label, .control .unit, summary, th, td")]
            .filter((e) => e.scrollWidth > e.clientWidth || e.scrollHeight > e.clientHeight)
            .map((e) => e.textContent)"""
        )
        assert cut == []
        assert browser.execute_script(outside) == []
        words = browser.execute_script(
            "return document.body.innerText + [...document.querySelectorAll('[title]')].map((e) => e.title).join(' ')"
        )
        for internal in ("ehsa.", "Scenario.", ":data:", ":func:", "``", "SPEC"):
            assert internal not in words, (preset, internal)
    browser.find_element("id", "tab-results").click()
    Select(browser.find_element("id", "folder")).select_by_value("sweep:faults")
    wait_for(browser, "return document.querySelector('[data-panel=\"map\"]') !== null")
    assert browser.execute_script(outside) == []


@pytest.mark.parametrize(
    "markup, plain",
    [
        (
            "Position control (:data:`ehsa.blocks.CONTROLLERS`), saturated to ``±CorMax``.",
            "Position control, saturated to ±CorMax.",
        ),
        (
            "Wear and faults, each acting on what it degrades\n    (all 0 for a healthy servo; see ``Scenario.effective``).",
            "Wear and faults, each acting on what it degrades (all 0 for a healthy servo).",
        ),
        ("Dry friction; the laws are in :data:`ehsa.blocks.FRICTION_LAWS`.", "Dry friction."),
        (
            "the reference stepping (SPEC §4), or the event-located exact solution",
            "the reference stepping, or the event-located exact solution",
        ),
        (
            "stick band (Karnopp); 'auto': dt·(FSJ + FDJ)/(2·MJ)",
            "stick band (Karnopp); 'auto': dt·(FSJ + FDJ)/(2·MJ)",
        ),
        (
            "Each is a :class:`block <ehsa.blocks.base.Block>` of :func:`~ehsa.core.stepping.step`.",
            "Each is a block of step.",
        ),
    ],
)
def test_markup_reads_as_plain_words(markup, plain):
    assert plain_text(markup) == plain


def raw(server: str, method: str, path: str, headers: dict, body: bytes = b"") -> tuple[int, dict]:
    """A request with exactly these headers (no client adding its own)."""
    host, port = urllib.parse.urlsplit(server).netloc.split(":")
    connection = http.client.HTTPConnection(host, int(port), timeout=60)
    connection.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
    for name, value in {**headers, "Content-Length": str(len(body))}.items():
        connection.putheader(name, value)
    connection.endheaders(body)
    answer = connection.getresponse()
    status, data = answer.status, json.loads(answer.read())
    connection.close()
    return status, data


def test_other_sites_cannot_use_the_explorer(server):
    host = urllib.parse.urlsplit(server).netloc
    run = json.dumps({"source": {"preset": "pcomg2"}}).encode()
    json_type = {"Content-Type": "application/json"}
    status, answer = raw(server, "GET", "/api/start", {"Host": "attacker.example:8050"})  # DNS rebinding
    assert status == 403 and answer["error"].startswith("Host = 'attacker.example:8050'")
    status, answer = raw(
        server, "POST", "/api/run", {"Host": host, "Origin": "http://attacker.example", **json_type}, run
    )
    assert status == 403 and "another site" in answer["error"]
    status, answer = raw(server, "POST", "/api/run", {"Host": host, "Content-Type": "text/plain"}, run)
    assert status == 415 and "application/json" in answer["error"]
    status, answer = raw(
        server, "POST", "/api/run", {"Host": host, "Origin": f"http://{host}", **json_type}, run
    )
    assert (
        status == 200 and answer["runs"][0]["metrics"] == ehsa.simulate(ehsa.load_scenario("pcomg2")).metrics
    )


def test_results_are_read_only_from_inside_and_damage_is_one_line(server):
    status, answer = request(server + "api/fit?path=leak")  # its fit.json links outside
    assert status == 403 and "outside the folder this explorer serves" in answer["error"]
    status, answer = request(server + "api/sweep?path=damaged")
    assert status == 400 and answer["error"].startswith("path = 'damaged': its runs.parquet cannot be read")
    status, answer = request(server + "api/run")  # a GET where a POST is taken
    assert status == 405 and answer["error"] == "GET /api/run: takes POST"


def test_runs_whose_cost_cannot_be_bounded_are_refused(server):
    event = {
        "source": {"preset": "belt-stick-slip"},
        "overrides": {"solver.method": "event", "solver.duration": "1e4"},
    }
    status, answer = request(server + "api/run", event)
    assert status == 400 and answer["error"].startswith("solver.method = 'event': the explorer runs")


def test_a_result_that_overflows_is_a_message(server):
    overflow = {
        "command.kind": "sine",
        "command.offset": "1.7e308",
        "command.amplitude": "1.7e308",
        "command.frequency": "10",
        "command.phase": "0",
        "command.time": "0",
    }
    status, answer = request(server + "api/run", {"source": {"preset": "pcomg2"}, "overrides": overflow})
    assert status == 422 and answer["error"].startswith("the run's com trace is not finite")
