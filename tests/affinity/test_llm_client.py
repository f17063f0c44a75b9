"""The chat-completions client, run against a small local HTTP server started by the test that
speaks the OpenAI chat-completions protocol (POST /v1/chat/completions); no network is used."""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable, Iterator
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
Reply = Callable[[dict], tuple[int, str, float]]  # request body -> (status, body, delay)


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
    def __init__(self, replies: list[Reply]) -> None:
        self.replies = replies
        self.requests: list[tuple[dict, dict]] = []
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                outer.requests.append((dict(self.headers), body))
                assert self.path == "/v1/chat/completions"
                reply = outer.replies[min(len(outer.requests), len(outer.replies)) - 1]
                status, text, delay = reply(body)
                time.sleep(delay)
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.end_headers()
                    self.wfile.write(text.encode())
                except (BrokenPipeError, ConnectionResetError):
                    pass

            def log_message(self, *args) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def serve(monkeypatch) -> Iterator[Callable[[list[Reply]], Server]]:
    monkeypatch.setenv("TEST_LLM_KEY", KEY)
    servers: list[Server] = []

    def start(replies: list[Reply]) -> Server:
        servers.append(Server(replies))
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


def const(status: int, text: str, delay: float = 0.0) -> Reply:
    return lambda body: (status, text, delay)


def test_structured_answer_and_request(serve):
    srv = serve([const(200, chat('{"relevant": ["Fridge"]}'))])
    got = client(srv.url).ask_relevance("Apple", ["Fridge", "Toilet"])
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


def test_query_relevance_script(serve, tmp_path, capsys):
    import importlib.util

    from loat_graph.paths import REPO_ROOT

    spec = importlib.util.spec_from_file_location(
        "query_relevance", REPO_ROOT / "scripts" / "query_relevance.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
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
