"""`blocksim serve`, its server side: the token, Origin and Host checks, the folder it keeps
to, the runs it makes off the request path (a flood of changes leaves one run going), the
editor's checks with the CLI's messages, saving with a backup, bounded and failed runs, export.
"""

import io
import json
import subprocess
import threading
import time
import zipfile

import numpy as np
import pytest
from conftest import LECTURE
from serve_helpers import BLOCKSIM, Server, served_copy
from websockets.exceptions import InvalidStatus

TASK = LECTURE / "task_space_control.yaml"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    served = Server(served_copy(tmp_path_factory.mktemp("serve"), TASK))
    yield served
    served.stop()


def law_error(result: dict, gamma: float) -> float:
    """The largest relative difference of the error plot's |e| from |e(0)| e^(-Gamma t) while
    the law is above 1e-6 |e(0)| (further down, RK4's own error of about 1e-13 shows)."""
    plot = next(p for p in result["plots"] if p["group"] == "error")
    t, norm = np.array(result["t"]), np.array(plot["traces"][0]["y"], dtype=float)
    law = norm[0] * np.exp(-gamma * t)
    kept = law > 1e-6 * norm[0]
    return float(np.max(np.abs(norm[kept] - law[kept]) / law[kept]))


def test_the_page_needs_the_token(server):
    assert server.get("/", token=False)[0] == 403
    assert server.get("/?token=wrong", token=False)[0] == 403
    status, headers, body = server.get("/")
    assert status == 200 and b"explorer.js" in body
    assert "frame-ancestors 'none'" in headers["Content-Security-Policy"]
    assert headers["Referrer-Policy"] == "no-referrer"
    for path in ("/status", "/static/explorer.js", "/file?path=task_space_control.yaml",
                 "/export?client=x", "/palette", "/static/editor.js"):
        assert server.get(path, token=False)[0] == 403, path


def test_a_websocket_without_the_token_or_from_a_foreign_origin_is_refused(server):
    with pytest.raises(InvalidStatus) as refused:
        server.socket(token="wrong")
    assert refused.value.response.status_code == 403
    with pytest.raises(InvalidStatus) as refused:
        server.socket(origin="http://evil.example")
    assert refused.value.response.status_code == 403


def test_a_foreign_origin_or_host_is_refused(server):
    status, _, body = server.get("/status", Origin="http://evil.example")
    assert status == 403 and b"Origin 'http://evil.example' is not this server" in body
    status, _, body = server.get("/status", Host=f"evil.example:{server.port}")  # DNS rebinding
    assert status == 403 and b"is not this server" in body
    assert server.get("/status", Origin=server.origin)[0] == 200


def test_only_the_diagrams_folder_is_readable(server, tmp_path):
    folder = server.diagram.parent
    (folder.parent / "secret.txt").write_text("not yours")
    (folder / "inside.txt").write_text("yours")
    (folder / "link.txt").symlink_to(folder.parent / "secret.txt")
    assert server.get("/file?path=inside.txt")[2] == b"yours"
    for path in ("../secret.txt", "/etc/passwd", "link.txt", "%2e%2e/secret.txt",
                 "sub/../../secret.txt"):
        status, _, body = server.get(f"/file?path={path}")
        assert status == 403 and b"outside" in body, path
    assert server.get("/file?path=missing.yaml")[0] == 404
    assert server.get("/static/../serve/app.py")[0] == 404


def test_a_slider_change_runs_the_new_law(server):
    page = server.socket()
    try:
        first = page.until("diagram")
        assert [p["name"] for p in first["parameters"] if p["kind"] == "number"] == [
            "Gamma", "period"]
        gamma = next(p for p in first["parameters"] if p["name"] == "Gamma")
        assert (gamma["min"], gamma["max"], gamma["value"]) == (0.0, 20.0, 5.0)
        assert 'data-block="jinv"' in first["svg"]
        result = page.until("result")
        assert result["status"] == "ok" and law_error(result, 5.0) < 1e-5
        seq = page.send("set", values={"Gamma": "12"})
        result = page.until("result", seq)
        assert result["seq"] == seq and result["engine"] == "fused"
        assert law_error(result, 12.0) < 1e-5 and law_error(result, 5.0) > 0.5
    finally:
        page.close()


def test_a_flood_of_changes_leaves_one_run_going_and_the_server_answering(server):
    page = server.socket()
    page.until("result")
    statuses, answers, stop = [], [], threading.Event()

    def watch():
        while not stop.is_set():
            started = time.perf_counter()
            body = server.get("/status")[2]
            answers.append(time.perf_counter() - started)
            statuses.append(json.loads(body))
            time.sleep(0.02)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        gammas = np.linspace(1.0, 20.0, 200)
        started = time.perf_counter()
        for gamma in gammas:
            page.send("set", values={"Gamma": f"{gamma:.6g}"})
            time.sleep(1.0 / 200)
        sent = time.perf_counter() - started
        last = page.until("result", page.seq)
    finally:
        stop.set()
        watcher.join()
        page.close()
    assert sent < 2.0
    assert last["seq"] == page.seq and law_error(last, 20.0) < 1e-5
    assert max(s["running"] for s in statuses) <= 1
    runs = statuses[-1]["runs_started"] - statuses[0]["runs_started"]
    assert 1 <= runs < 200
    assert max(answers) < 1.0, f"/status took {max(answers):.3f} s during the flood"


def test_the_editor_reports_the_clis_errors_at_their_lines(server, tmp_path):
    page = server.socket()
    try:
        text = page.until("diagram")["text"]
        wrong = text.replace("type: Gain", "type: Gian")
        errors = page.until("errors", page.send("edit", text=wrong))["errors"]
        written = server.diagram.with_name("wrong.yaml")
        written.write_text(wrong)
        cli = subprocess.run([BLOCKSIM, "validate", server.diagram.name], capture_output=True,
                             text=True, cwd=server.diagram.parent)
        assert cli.returncode == 0  # the file on disk is untouched by an edit
        cli = subprocess.run([BLOCKSIM, "validate", "wrong.yaml"], capture_output=True,
                             text=True, cwd=server.diagram.parent)
        expected = [line.removeprefix("error: ").replace("wrong.yaml", server.diagram.name)
                    for line in cli.stderr.splitlines()]
        assert [e["message"] for e in errors] == expected
        line = wrong.splitlines().index(next(x for x in wrong.splitlines() if "Gian" in x)) + 1
        assert [e["line"] for e in errors] == [line]
        assert "unknown block type 'Gian'; did you mean 'Gain'?" in errors[0]["message"]
        seq = page.send("save")
        refused = page.until("errors", seq)["errors"]
        assert refused[0]["message"].endswith("not saved: the text has errors; fix the errors "
                                              "shown first; the file on disk is unchanged")
        assert server.diagram.read_text() == text
    finally:
        page.close()


def test_save_writes_the_file_and_keeps_the_old_one(server):
    page = server.socket()
    try:
        text = page.until("diagram")["text"]
        changed = text.replace("Gamma: 5.0", "Gamma: 6.0")
        assert changed != text
        diagram = page.until("diagram", page.send("edit", text=changed))
        assert next(p["value"] for p in diagram["parameters"] if p["name"] == "Gamma") == 6.0
        saved = page.until("saved", page.send("save"))
        assert saved["backup"] == "task_space_control.yaml.bak"
        assert server.diagram.read_text() == changed
        assert server.diagram.with_name(saved["backup"]).read_text() == text
        page.send("edit", text=text)
        page.until("saved", page.send("save"))
        assert server.diagram.read_text() == text
    finally:
        page.close()


def test_export_gives_the_runs_traces_and_report(server):
    page = server.socket()
    try:
        client = page.until("diagram")["client"]
        page.until("result", page.send("set", values={"Gamma": "8"}))
        status, headers, body = server.get(f"/export?client={client}")
    finally:
        page.close()
    assert status == 200 and headers["Content-Type"] == "application/zip"
    archive = zipfile.ZipFile(io.BytesIO(body))
    assert sorted(archive.namelist()) == ["report.html", "run.json", "traces.csv", "traces.npz"]
    traces = np.load(io.BytesIO(archive.read("traces.npz")))
    assert traces["t"].shape == (10001,)
    assert b'"Gamma": 8.0' in archive.read("run.json")


def test_bad_values_and_messages_get_their_error(server):
    page = server.socket()
    try:
        page.until("result")
        errors = page.until("errors", page.send("set", values={"Gamma": "__import__('os')"}))
        assert "Gamma" in errors["errors"][0]["message"] and errors["errors"][0]["line"] == 9
        errors = page.until("errors", page.send("set", values={"Gamma": {"a": 1}}))
        assert errors["errors"][0]["message"] == "each value is a number or a text of a number"
        page.websocket.send("not json")
        assert page.until("errors")["errors"][0]["message"] == "a message that is not JSON"
        errors = page.until("errors", page.send("set", values={}, settings={"t_final": "1e7"}))
        assert errors["errors"][0]["message"].endswith(
            "the explorer runs at most 2,000,000 steps, and t_final / dt = 10,000,000,000; "
            "raise dt or shorten t_final, or use blocksim run")
    finally:
        page.close()


def test_a_failed_run_shows_its_message_and_the_traces_up_to_the_failure(tmp_path):
    diagram = tmp_path / "blowup.yaml"
    diagram.write_text("""
simulation: {t_final: 50.0, dt: 0.5}
blocks:
  c: {type: Constant, value: 10.0}
  i: {type: Integrator}
  g: {type: Gain, gain: 1e306}
wires:
  - c -> i
  - i -> g
""")
    cli = subprocess.run([BLOCKSIM, "run", str(diagram), "--no-plots", "-o", str(tmp_path / "o")],
                         capture_output=True, text=True)
    served = Server(diagram)
    try:
        page = served.socket()
        result = page.until("result")
        page.close()
    finally:
        served.stop()
    assert cli.returncode == 1 and result["status"] == "failed"
    assert f"error: {result['message']}" == cli.stderr.splitlines()[0]
    assert result["t_end"] == 17.5 and result["samples"] == len(result["t"]) == 36
    assert "up to t = 17.5 s" in cli.stderr


def test_a_run_longer_than_its_bound_is_stopped(tmp_path):
    diagram = tmp_path / "long.yaml"
    diagram.write_text("""
simulation: {t_final: 1000.0, dt: 0.001, solver: rk45}
blocks:
  c: {type: Sine, amplitude: 1.0, omega: 300.0}
  i: {type: Integrator}
wires:
  - c -> i
""")
    served = Server(diagram, "--max-seconds", "0.5")
    try:
        page = served.socket()
        result = page.until("result", timeout=60)
        page.close()
    finally:
        served.stop()
    assert result["status"] == "failed"
    assert result["message"] == ("stopped after 0.5 s, the explorer's bound for a run (blocksim "
                                 "serve --max-seconds); the traces end there")
    assert 0 <= result["t_end"] < 1000.0 and result["samples"] >= len(result["t"]) >= 1


def test_a_port_in_use_and_a_missing_file_exit_2(server, tmp_path):
    busy = subprocess.run([BLOCKSIM, "serve", str(server.diagram), "--port", str(server.port),
                           "--no-browser"], capture_output=True, text=True, timeout=60)
    assert busy.returncode == 2
    assert busy.stderr == (f"error: port {server.port} on 127.0.0.1 is in use; give another "
                           "with --port, or --port 0 for a free one\n")
    missing = subprocess.run([BLOCKSIM, "serve", str(tmp_path / "none.yaml"), "--no-browser"],
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and "none.yaml: no such file" in missing.stderr


def test_without_the_extra_it_says_what_to_install(tmp_path):
    script = ("import sys; sys.modules['starlette'] = None\n"
              "from blocksim.cli import main; main(['serve', 'x.yaml'])")
    done = subprocess.run([BLOCKSIM.with_name("python"), "-c", script], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr == ("error: blocksim serve needs the serve extra (starlette is not "
                           "installed); pip install 'blocksim[serve]'\n")


def test_a_repeated_change_gets_the_same_result_and_an_edit_drops_values_it_removed(server):
    page = server.socket()
    try:
        text = page.until("diagram")["text"]
        first = page.until("result", page.send("set", values={"Gamma": "7", "period": "4"}))
        again = page.until("result", page.send("set", values={"Gamma": "7", "period": "4"}))
        assert again["seq"] == first["seq"] + 1 and again["plots"] == first["plots"]
        fixed = text.replace("  period: 5\n", "").replace("period: period", "period: 5")
        shown = page.until("diagram", page.send("edit", text=fixed))["parameters"]
        assert [p["name"] for p in shown] == ["Gamma"]
        result = page.until("result")  # run with Gamma = 7; period's value is dropped
        assert result["status"] == "ok" and law_error(result, 7.0) < 1e-5
        errors = page.until("errors", page.send("set", values={"Gama": "7"}))["errors"]
        assert "Gama" in errors[0]["message"]  # a name never in the text is still an error
    finally:
        page.close()


def test_a_bug_of_blocksims_is_one_message_as_the_cli_gives_it(tmp_path, monkeypatch):
    from blocksim.serve import session as sessions
    from blocksim.serve.folder import Folder

    def broken(text, file):
        raise RuntimeError("boom")
    monkeypatch.setattr(sessions, "examine", broken)
    path, sent = served_copy(tmp_path, TASK), []
    worker = sessions.Worker()
    try:
        session = sessions.Session(Folder(path), path.name, "c", worker, sent.append, 30.0)
        session.refresh()
    finally:
        worker.stop()
    assert sent == [{"type": "errors", "seq": 0, "errors": [{
        "line": None, "block": None, "message": "task_space_control.yaml: internal error: "
        "RuntimeError: boom; please report it with the diagram file"}]}]


def test_a_gestures_answer_is_written_before_the_worker_goes_on(tmp_path):
    """The worker holds the GIL as it checks, draws and runs: the event loop that writes the
    page's answer would wait for it, so the worker waits for the answer to be written."""
    from blocksim.serve import session as sessions
    from blocksim.serve.folder import Folder

    done = []

    class Written:  # what the app's send returns: set once the loop has written the message
        def __init__(self, kind):
            self.kind = kind

        def wait(self, timeout):
            done.append(("waited for", self.kind, timeout))
            return True

    def send(message):
        done.append(("sent", message["type"]))
        return Written(message["type"])
    path = served_copy(tmp_path, TASK)
    worker = sessions.Worker()
    try:
        session = sessions.Session(Folder(path), path.name, "c", worker, send, 30.0)
        session.want(seq=1, gesture=("move_block", {"block": "fk", "column": 4, "row": 2}))
        worker.call(lambda: None).result(timeout=60)  # the refresh made, its run too
    finally:
        worker.stop()
    assert done[:3] == [("sent", "edited"), ("waited for", "edited", sessions.ANSWERED),
                        ("sent", "diagram")]


def test_a_gesture_is_answered_with_its_text_or_refused_with_validates_message(server, tmp_path):
    page = server.socket()
    try:
        text = page.until("diagram")["text"]
        seq = page.send("gesture", op="add_wire", args={"source": "gamma", "target": "error.in1"})
        refused = page.until("refused", seq)
        seq = page.send("gesture", op="move_block", args={"block": "fk", "column": 4, "row": 2})
        edited = page.until("edited", seq)
        drawn = page.until("diagram", seq)
        wrong = page.until("errors", page.send("gesture", op="eval", args={}))
        bad = page.until("refused", page.send("gesture", op="move_block", args={"block": "fk"}))
        ahead = page.until("errors", page.send("ahead", op="delete_block", args={"name": "fk"}))
    finally:
        page.close()
    would = tmp_path / TASK.name
    would.write_text(text + "  - gamma -> error.in1\n")
    cli = subprocess.run([BLOCKSIM, "validate", would.name], capture_output=True, text=True, cwd=tmp_path)
    assert [e["message"] for e in refused["errors"]] == [cli.stderr.strip().removeprefix("error: ")]
    assert edited["text"] == text.replace("  fk:      {type: ForwardKinematics, robot: arm}",
                                          "  fk:      {type: ForwardKinematics, robot: arm, layout: {column: 4, row: 2}}")
    assert drawn["text"] == edited["text"] and drawn["draft"] is False
    assert (drawn["geometry"]["blocks"]["fk"]["column"], drawn["geometry"]["blocks"]["fk"]["row"]) == (4, 2)
    assert wrong["errors"][0]["message"].startswith("a gesture is one of add_block, delete_block")
    assert bad["errors"][0]["message"] == "move_block takes block, column, row"
    assert ahead["errors"][0]["message"] == \
        "ahead is a gesture of move_block, add_wire, rename_block with its arguments"
    assert server.diagram.read_text() == TASK.read_text()  # nothing is saved but by Save


def test_the_palette_holds_every_block_type_with_its_family_and_equation(server):
    from blocksim.library import CATALOGUE
    status, _, body = server.get("/palette")
    entries = json.loads(body)
    assert status == 200
    assert [e["type"] for e in entries] == [*CATALOGUE, "Subsystem"]
    by_type = {e["type"]: e for e in entries}
    assert by_type["Sum"]["family"] == "math" and by_type["Sum"]["equation"] == CATALOGUE["Sum"].equation
    assert by_type["ForwardKinematics"]["symbol"].startswith("<svg")
    assert [p["name"] for p in by_type["Gain"]["params"]][0] == "gain"
