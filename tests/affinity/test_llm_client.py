"""The chat-completions client, run against a small local HTTP server started by the test that
speaks the OpenAI chat-completions protocol (POST /v1/chat/completions); no network is used."""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from loat_graph.affinity.llm_client import (
    ChatCompletionsClient,
    EndpointError,
    EndpointSettings,
    fill_table,
)
from loat_graph.affinity.prompt import MalformedAnswerError
from loat_graph.affinity.relevance import RelevanceTable

KEY = "sk-test-secret-123"
# request body -> (status, body, delay[, extra headers]), or a Raw reply written as it is
Reply = Callable[[dict], "tuple | Raw"]


@dataclass
class Raw:
    """Bytes written to the socket as they are (no status line or headers added), ``interval``
    seconds apart one byte at a time when ``interval`` > 0; the connection is closed after."""

    data: bytes
    interval: float = 0.0


def chat(content: str) -> str:
    return json.dumps(
        {
            "id": "x",
            "object": "chat.completion",
            "choices": [{"index": 0, "message": {"role": "assistant", "content": content}}],
        }
    )


def answer_by_target(rules: dict[str, list[str]]) -> Reply:
    """Answer like a model: the relevant names for the target named in the user message."""

    def reply(body: dict) -> tuple[int, str, float]:
        user = body["messages"][1]["content"]
        target = user.split("(category ")[1].split(")")[0]
        asked = [ln[2:].split(":")[0] for ln in user.splitlines() if ln.startswith("- ")]
        rel = [o for o in rules.get(target, []) if o in asked]
        return 200, chat(json.dumps({"relevant": rel})), 0.0

    return reply


class Server:
    """A chat-completions server on a loopback address, one thread per request (daemons; a raw
    reply writes at most ``MAX_RAW_S`` seconds), stopped by the ``serve`` fixture.

    ``requests`` records (method, path, headers, body) of every request, GET included."""

    MAX_RAW_S = 10.0

    def __init__(self, replies: list[Reply], host: str = "127.0.0.1") -> None:
        self.replies = replies
        self.requests: list[tuple[dict, dict]] = []
        self.seen: list[tuple[str, str, dict]] = []
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802
                outer.seen.append(("GET", self.path, dict(self.headers)))
                self.send_response(200)
                self.end_headers()
                self.wfile.write(chat('{"relevant": []}').encode())

            def do_POST(self) -> None:  # noqa: N802
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                outer.seen.append(("POST", self.path, dict(self.headers)))
                outer.requests.append((dict(self.headers), body))
                reply = outer.replies[min(len(outer.requests), len(outer.replies)) - 1]
                got = reply(body)
                try:
                    if isinstance(got, Raw):
                        self._raw(got)
                        return
                    status, text, delay, *extra = got
                    time.sleep(delay)
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    for k, v in (extra[0] if extra else {}).items():
                        self.send_header(k, v)
                    self.end_headers()
                    self.wfile.write(text.encode())
                except (BrokenPipeError, ConnectionResetError):
                    pass

            def _raw(self, got: Raw) -> None:
                if got.interval <= 0:
                    self.wfile.write(got.data)
                    return
                stop = time.monotonic() + outer.MAX_RAW_S
                for i in range(len(got.data)):
                    if time.monotonic() > stop:
                        return
                    self.wfile.write(got.data[i : i + 1])
                    self.wfile.flush()
                    time.sleep(got.interval)

            def log_message(self, *args) -> None:
                pass

        self.httpd = ThreadingHTTPServer((host, 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://{host}:{self.httpd.server_address[1]}/v1"
        threading.Thread(target=self.httpd.serve_forever, args=(0.05,), daemon=True).start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def serve(monkeypatch) -> Iterator[Callable[..., Server]]:
    monkeypatch.setenv("TEST_LLM_KEY", KEY)
    servers: list[Server] = []

    def start(replies: list[Reply], host: str = "127.0.0.1") -> Server:
        servers.append(Server(replies, host))
        return servers[-1]

    yield start
    for s in servers:
        s.close()


def client(url: str, sleeps: list[float] | None = None, **kw) -> ChatCompletionsClient:
    s = EndpointSettings(
        base_url=url,
        model="test-model",
        api_key_env="TEST_LLM_KEY",
        timeout_s=kw.pop("timeout_s", 2.0),
        max_retries=kw.pop("max_retries", 2),
        backoff_s=0.5,
        **kw,
    )
    return ChatCompletionsClient(s, sleep=(sleeps.append if sleeps is not None else lambda _: None))


def const(status: int, text: str, delay: float = 0.0, headers: dict | None = None) -> Reply:
    return lambda body: (status, text, delay, headers or {})


def raw(data: bytes, interval: float = 0.0) -> Reply:
    return lambda body: Raw(data, interval)


def test_structured_answer_and_request(serve):
    srv = serve([const(200, chat('{"relevant": ["Fridge"]}'))])
    got = client(srv.url).ask_relevance("Apple", ["Fridge", "Toilet"])
    assert srv.seen[0][:2] == ("POST", "/v1/chat/completions")
    assert got == frozenset({"Fridge"})
    headers, body = srv.requests[0]
    assert headers["Authorization"] == f"Bearer {KEY}"
    assert body["model"] == "test-model" and body["temperature"] == 0.0
    assert body["response_format"] == {"type": "json_object"}
    assert "- Toilet: toilet" in body["messages"][1]["content"]


def test_retries_with_backoff_then_succeeds(serve, caplog):
    srv = serve(
        [
            const(500, "oops"),
            const(200, chat("not json")),
            const(429, "slow down"),
            const(200, chat('{"relevant": []}')),
        ]
    )
    sleeps: list[float] = []
    with caplog.at_level(logging.WARNING, logger="loat_graph.affinity.llm_client"):
        got = client(srv.url, sleeps, max_retries=3).ask_relevance("Apple", ["Fridge"])
    assert got == frozenset() and len(srv.requests) == 4
    assert sleeps == [0.5, 1.0, 2.0]  # exponential backoff
    assert all(KEY not in r.getMessage() for r in caplog.records)


def test_nonsense_answer_raises_after_retries(serve):
    srv = serve([const(200, chat('{"relevant": ["Spaceship"]}'))])
    with pytest.raises(MalformedAnswerError, match="still malformed after 3 tries.*Spaceship"):
        client(srv.url).ask_relevance("Apple", ["Fridge"])
    srv2 = serve([const(200, '{"no": "choices"}')])
    with pytest.raises(MalformedAnswerError, match=r"no choices\[0\].message.content"):
        client(srv2.url, max_retries=0).ask_relevance("Apple", ["Fridge"])


def test_timeout_gives_clear_error(serve):
    srv = serve([const(200, chat('{"relevant": []}'), delay=1.0)])
    with pytest.raises(EndpointError, match="giving up after 2 tries.*(timed out|Timeout)"):
        client(srv.url, timeout_s=0.2, max_retries=1).ask_relevance("Apple", ["Fridge"])


def test_client_errors_are_not_retried_and_key_never_shown(serve):
    srv = serve([const(401, json.dumps({"error": f"bad key {KEY}"}))])
    with pytest.raises(EndpointError, match="HTTP 401.*not retried") as info:
        client(srv.url).ask_relevance("Apple", ["Fridge"])
    assert len(srv.requests) == 1
    assert KEY not in str(info.value) and "***" in str(info.value)


def test_missing_key_variable(serve, monkeypatch):
    monkeypatch.delenv("TEST_LLM_KEY")
    srv = serve([const(200, chat('{"relevant": []}'))])
    with pytest.raises(EndpointError, match="TEST_LLM_KEY that should hold the API key"):
        client(srv.url).ask_relevance("Apple", ["Fridge"])
    assert srv.requests == []


RULES = {"Apple": ["Fridge", "CounterTop"], "Pen": ["Desk"]}


def test_fill_table_writes_and_resumes(serve, tmp_path):
    srv = serve([answer_by_target(RULES)])
    path = tmp_path / "t.json"
    objects = ["Fridge", "CounterTop", "Desk", "Apple"]
    t = fill_table(
        client(srv.url), path, ["Apple", "Pen"], objects, batch_size=2, today="2026-12-13"
    )
    assert len(srv.requests) == 4  # 2 targets x 2 batches
    back = RelevanceTable.load(path)
    assert back.relevance("Apple", objects).tolist() == [1.0, 1.0, 0.0, 1.0]
    assert back.relevance("Pen", objects).tolist() == [0.0, 0.0, 1.0, 0.0]
    assert back.rows["Pen"].answered_by == f"test-model via {srv.url}"
    assert back.provenance["runs"][0]["targets"] == ["Apple", "Pen"]
    assert back.to_dict() == t.to_dict()
    # extending with a new object asks only the new pairs
    fill_table(client(srv.url), path, ["Apple", "Pen"], [*objects, "Sink"])
    assert len(srv.requests) == 6
    assert RelevanceTable.load(path).value("Pen", "Sink") == 0


def test_partial_run_never_corrupts_the_table(serve, tmp_path):
    good = answer_by_target(RULES)
    srv = serve([good, const(200, chat("I think a desk?"))])
    path = tmp_path / "t.json"
    with pytest.raises(MalformedAnswerError):
        fill_table(client(srv.url, max_retries=1), path, ["Apple", "Pen"], ["Fridge", "Desk"])
    t = RelevanceTable.load(path)  # still a valid table, with the finished target only
    assert t.targets == ("Apple",) and t.value("Apple", "Fridge") == 1
    assert [p.name for p in tmp_path.iterdir()] == ["t.json"]
    srv.replies = [good]
    srv.requests.clear()
    fill_table(client(srv.url), path, ["Apple", "Pen"], ["Fridge", "Desk"])
    assert len(srv.requests) == 1  # the rerun asks only for Pen
    assert RelevanceTable.load(path).value("Pen", "Desk") == 1


def _script():
    from tests.scripts import load_script

    return load_script("query_relevance")


def test_query_relevance_script(serve, tmp_path, capsys):
    mod = _script()
    srv = serve([answer_by_target(RULES)])
    path = tmp_path / "q.json"
    rc = mod.main(
        [
            "--base-url",
            srv.url,
            "--model",
            "m",
            "--api-key-env",
            "TEST_LLM_KEY",
            "--table",
            str(path),
            "--targets",
            "Apple",
            "Pen",
            "--objects",
            "Fridge",
            "Desk",
            "CounterTop",
        ]
    )
    assert rc == 0 and len(srv.requests) == 2
    assert RelevanceTable.load(path).relevance("Apple", ["Fridge", "Desk"]).tolist() == [1.0, 0.0]
    assert KEY not in capsys.readouterr().out
    with pytest.raises(ValueError, match="did you mean Apple"):
        mod.main(
            ["--base-url", srv.url, "--model", "m", "--table", str(path), "--targets", "Appel"]
        )
    assert mod.expand_targets(["hoz22"], mod.vocabulary())[:2] == ["AlarmClock", "Book"]


# --- Faults: redirects, broken transports, trickling servers (issue 11) ---

RESPONSE = (
    b"HTTP/1.0 200 OK\r\nContent-Type: application/json\r\n\r\n" + chat('{"relevant": []}').encode()
)
TRUNCATED = b"HTTP/1.0 200 OK\r\nContent-Length: 500\r\n\r\n" + chat("{")[:40].encode()
GARBAGE = b"garbage\r\n\r\n"
TRANSIENT = {
    "truncated body": (TRUNCATED, "IncompleteRead"),
    "garbage status line": (GARBAGE, "BadStatusLine"),
    "closed without answer": (b"", "RemoteDisconnected"),
}


def _other_host() -> str:
    """Another loopback address for "another host" (127.0.0.2 where it can be bound)."""
    import socket

    with socket.socket() as s:
        try:
            s.bind(("127.0.0.2", 0))
            return "127.0.0.2"
        except OSError:
            return "localhost"


def _one_line_naming(msg: str, url: str) -> None:
    assert "\n" not in msg and url in msg and KEY not in msg


@pytest.mark.parametrize("code", [301, 302, 303, 307, 308])
def test_redirect_to_another_host_is_refused_and_the_key_stays(serve, tmp_path, code):
    other = serve([const(200, chat('{"relevant": ["Fridge"]}'))], host=_other_host())
    srv = serve([const(code, "", 0.0, {"Location": other.url + "/chat/completions"})])
    path = tmp_path / "t.json"
    with pytest.raises(
        EndpointError, match=f"HTTP {code} from .* redirects to .*another host"
    ) as info:
        fill_table(client(srv.url), path, ["Apple"], ["Fridge"])
    _one_line_naming(str(info.value), srv.url)
    assert len(srv.requests) == 1  # refused, not retried
    assert other.seen == []  # the other host got no request at all, so no Authorization
    assert not path.exists()  # nothing written to the table


def test_redirect_that_would_turn_the_post_into_a_get_is_refused(serve):
    srv = serve([const(302, "", 0.0, {"Location": "/v1/elsewhere"})])
    with pytest.raises(EndpointError, match="HTTP 302 .* refused .*turn the POST into a GET"):
        client(srv.url).ask_relevance("Apple", ["Fridge"])
    assert [m for m, _, _ in srv.seen] == ["POST"]


def test_same_origin_307_is_followed_with_method_body_and_key(serve):
    srv = serve(
        [
            const(307, "", 0.0, {"Location": "/v2/chat/completions"}),
            const(200, chat('{"relevant": ["Fridge"]}')),
        ]
    )
    assert client(srv.url).ask_relevance("Apple", ["Fridge"]) == frozenset({"Fridge"})
    assert [(m, p) for m, p, _ in srv.seen] == [
        ("POST", "/v1/chat/completions"),
        ("POST", "/v2/chat/completions"),
    ]
    assert srv.requests[0][1] == srv.requests[1][1]
    assert all(h["Authorization"] == f"Bearer {KEY}" for h, _ in srv.requests)


@pytest.mark.parametrize("fault", list(TRANSIENT))
def test_transport_errors_are_retried_and_end_in_one_line(serve, fault):
    data, name = TRANSIENT[fault]
    srv = serve([raw(data)])
    sleeps: list[float] = []
    with pytest.raises(EndpointError, match=f"giving up after 3 tries; last error: {name}") as info:
        client(srv.url, sleeps).ask_relevance("Apple", ["Fridge"])
    _one_line_naming(str(info.value), srv.url)
    assert len(srv.requests) == 3 and sleeps == [0.5, 1.0]


@pytest.mark.parametrize("fault", list(TRANSIENT))
def test_success_after_one_transient_failure(serve, caplog, fault):
    srv = serve([raw(TRANSIENT[fault][0]), const(200, chat('{"relevant": ["Fridge"]}'))])
    sleeps: list[float] = []
    with caplog.at_level(logging.WARNING, logger="loat_graph.affinity.llm_client"):
        got = client(srv.url, sleeps).ask_relevance("Apple", ["Fridge"])
    assert got == frozenset({"Fridge"}) and len(srv.requests) == 2 and sleeps == [0.5]
    assert TRANSIENT[fault][1] in caplog.text and KEY not in caplog.text


def test_timeout_bounds_the_whole_request_not_each_read(serve):
    # The probe: --timeout 3 against a server sending one byte every 2 s (here 2.5 s).
    srv = serve([raw(RESPONSE, interval=2.0)])
    start = time.monotonic()
    with pytest.raises(
        EndpointError, match="TimeoutError: no complete answer within 2.5 s"
    ) as info:
        client(srv.url, timeout_s=2.5, max_retries=0).ask_relevance("Apple", ["Fridge"])
    assert time.monotonic() - start < 2.5 + 1.0
    _one_line_naming(str(info.value), srv.url)


def test_script_prints_one_line_and_exits_2(serve, tmp_path, capsys):
    mod = _script()
    other = serve([const(200, chat('{"relevant": ["Fridge"]}'))], host=_other_host())
    redirect = serve([const(302, "", 0.0, {"Location": other.url + "/chat/completions"})])
    truncated = serve([raw(TRUNCATED)])
    for srv in (redirect, truncated):
        path = tmp_path / "t.json"
        rc = mod.main(
            [
                "--base-url",
                srv.url,
                "--model",
                "m",
                "--api-key-env",
                "TEST_LLM_KEY",
                "--table",
                str(path),
                "--targets",
                "Apple",
                "--objects",
                "Fridge",
                "--retries",
                "1",
                "--backoff",
                "0",
            ]
        )
        out, err = capsys.readouterr()
        assert rc == 2 and not path.exists() and KEY not in out + err
        line = err.strip().splitlines()[-1]
        assert line.startswith("query_relevance.py: error: ") and srv.url in line
        assert "Traceback" not in err
    assert other.seen == []
    with pytest.raises(EndpointError, match="not an http:// or https:// address"):
        client("ftp://127.0.0.1/v1")
