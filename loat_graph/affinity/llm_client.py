"""A client for any OpenAI-compatible chat-completions endpoint that answers the package's
relevance prompt and writes the answers into the relevance table, atomically after each batch.

Only the standard library is used (``urllib``). The API key is read from the environment
variable named in the settings at request time; it is never stored, logged or put in an error.
"""

from __future__ import annotations

import datetime as _dt
import http.client
import json
import logging
import os
import socket
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from loat_graph.affinity.prompt import (
    PROMPT_VERSION,
    SYSTEM_PROMPT,
    USER_PROMPT,
    MalformedAnswerError,
    build_messages,
    parse_answer,
)
from loat_graph.affinity.relevance import RelevanceTable

log = logging.getLogger(__name__)


class EndpointError(RuntimeError):
    """The endpoint could not be reached or kept failing after all retries."""


class _Refused(Exception):
    """An answer that is not retried and not followed (a redirect elsewhere, a bad URL)."""


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _origin(url: str) -> tuple[str, str, int | None]:
    """(scheme, host, port) of a URL, the default port filled in."""
    parts = urllib.parse.urlsplit(url)
    scheme = parts.scheme.lower()
    try:
        port = parts.port
    except ValueError:  # a port that is not a number
        port = -1
    return scheme, (parts.hostname or "").lower(), port or {"http": 80, "https": 443}.get(scheme)


class _Deadline:
    """Shuts down the connections of one request when ``seconds`` have passed since it started.

    A socket timeout bounds each read, so a server sending a byte now and then would keep a
    request alive for ever; shutting the connection down from a timer thread ends the blocked
    read (with an EOF or an ``OSError``), and ``expired`` tells the caller it was the deadline.
    The deadline holds a duplicate of each socket (shutting it down shuts the connection down,
    TLS handshake included), closed when the request ends, so no descriptor is ever reused.
    """

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self.expired = False
        self._socks: list[socket.socket] = []
        self._lock = threading.Lock()
        self._timer = threading.Timer(seconds, self._expire)
        self._timer.daemon = True

    def __enter__(self) -> _Deadline:
        self._timer.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._timer.cancel()
        with self._lock:
            for sock in self._socks:
                sock.close()
            self._socks.clear()

    def watch(self, sock: socket.socket) -> None:
        dup = sock.dup()
        with self._lock:
            self._socks.append(dup)
            if self.expired:
                _shutdown(dup)

    def _expire(self) -> None:
        with self._lock:
            self.expired = True
            for sock in self._socks:
                _shutdown(sock)


def _shutdown(sock: socket.socket) -> None:
    try:
        sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass  # the peer closed it already


def _watched(base: type[http.client.HTTPConnection], deadline: _Deadline) -> Callable[..., Any]:
    """A connection class whose TCP socket the deadline watches from the moment it connects."""

    def create_connection(*args: Any, **kwargs: Any) -> socket.socket:
        sock = socket.create_connection(*args, **kwargs)
        deadline.watch(sock)
        return sock

    class Watched(base):  # type: ignore[valid-type, misc]
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self._create_connection = create_connection

    return Watched


class _Watching:
    """What the HTTP and HTTPS handlers share: every connection they open is watched by the
    deadline (:func:`_watched`)."""

    def __init__(self, deadline: _Deadline) -> None:
        super().__init__()
        self._deadline = deadline

    def _open_watched(
        self, connection: type[http.client.HTTPConnection], req: urllib.request.Request
    ) -> http.client.HTTPResponse:
        return self.do_open(_watched(connection, self._deadline), req)  # type: ignore[attr-defined]


class _HTTPHandler(_Watching, urllib.request.HTTPHandler):
    def http_open(self, req: urllib.request.Request) -> http.client.HTTPResponse:
        return self._open_watched(http.client.HTTPConnection, req)


class _HTTPSHandler(_Watching, urllib.request.HTTPSHandler):
    def https_open(self, req: urllib.request.Request) -> http.client.HTTPResponse:
        return self._open_watched(http.client.HTTPSConnection, req)


class _SameOriginRedirects(urllib.request.HTTPRedirectHandler):
    """Follows only 307 and 308 (which keep the method and the body) to the same scheme, host and
    port; every other redirect is refused, so the key never reaches another host and a POST
    never turns into a GET."""

    max_redirections = 3

    def redirect_request(
        self, req: urllib.request.Request, fp: Any, code: int, msg: str, headers: Any, newurl: str
    ) -> urllib.request.Request:
        fp.close()
        if code in (307, 308) and _origin(newurl) == _origin(req.full_url):
            new = urllib.request.Request(
                newurl, data=req.data, headers=dict(req.headers), method=req.get_method()
            )
            for k, v in req.unredirected_hdrs.items():
                new.add_unredirected_header(k, v)
            return new
        why = (
            "another host"
            if _origin(newurl) != _origin(req.full_url)
            else "a redirect that would turn the POST into a GET"
        )
        raise _Refused(
            f"HTTP {code} from {req.full_url} redirects to {newurl}: refused ({why}; "
            "the key is sent to the configured endpoint only); set the base URL to "
            "the final address"
        )


@dataclass(frozen=True)
class EndpointSettings:
    """Where and how to ask.

    Args:
        base_url (str): e.g. ``"https://api.openai.com/v1"``; ``/chat/completions`` is appended.
        model (str): the model name the endpoint knows.
        api_key_env (str, optional): name of the environment variable holding the key;
            ``None`` sends no key (local servers). (default: ``"OPENAI_API_KEY"``)
        timeout_s (float): deadline of one try, the whole request: connecting, sending and
            reading every byte of the answer (not each socket read). (default: ``60``)
        max_retries (int): retries after the first try, on timeouts, transport errors (refused
            or dropped connections, truncated bodies, garbage status lines), HTTP 429 and 5xx and
            malformed answers. (default: ``4``)
        backoff_s (float): first wait; doubled after each failure. (default: ``1``)
        backoff_max_s (float): longest wait. (default: ``30``)
        temperature (float): sampling temperature. (default: ``0``)
        json_mode (bool): send ``response_format={"type": "json_object"}``. (default: ``True``)
    """

    base_url: str
    model: str
    api_key_env: str | None = "OPENAI_API_KEY"
    timeout_s: float = 60.0
    max_retries: int = 4
    backoff_s: float = 1.0
    backoff_max_s: float = 30.0
    temperature: float = 0.0
    json_mode: bool = True

    @property
    def url(self) -> str:
        return self.base_url.rstrip("/") + "/chat/completions"


class ChatCompletionsClient:
    """Sends chat requests with a whole-request deadline and exponential backoff.

    Redirects are followed only when they keep the method, the body and the origin (307 and 308
    to the same scheme, host and port); any other is refused, and the key is an unredirected
    header, so it is sent to the configured endpoint only. Every failure that ends a call is an
    :class:`EndpointError` (or a :class:`MalformedAnswerError` for answers that never parse)
    whose message is one line naming the endpoint URL, never the key.

    Args:
        settings (EndpointSettings): endpoint, model, key variable, retry policy.
        sleep (callable): waits between retries (tests pass a recorder). (default: ``time.sleep``)
    """

    def __init__(
        self, settings: EndpointSettings, sleep: Callable[[float], None] = time.sleep
    ) -> None:
        if settings.max_retries < 0 or not settings.timeout_s > 0:
            raise ValueError(
                f"EndpointSettings: max_retries ({settings.max_retries}) must be >= 0 "
                f"and timeout_s ({settings.timeout_s}) > 0"
            )
        scheme, host, port = _origin(settings.base_url)
        if scheme not in ("http", "https") or not host or port == -1:
            raise EndpointError(
                f"base URL {settings.base_url!r} is not an http:// or https:// address with a "
                "host, e.g. https://api.openai.com/v1"
            )
        self.settings = settings
        self._sleep = sleep

    def _key(self) -> str | None:
        env = self.settings.api_key_env
        if env is None:
            return None
        key = os.environ.get(env)
        if not key:
            raise EndpointError(
                f"the environment variable {env} that should hold the API key for "
                f"{self.settings.base_url} is not set; export it, or set "
                "api_key_env=None for an endpoint without a key"
            )
        return key

    def _scrub(self, text: str, key: str | None) -> str:
        return _one_line(text.replace(key, "***") if key else text)

    def _post(self, body: dict[str, Any], key: str | None) -> dict[str, Any]:
        """One try: the answer's JSON object, read whole within ``timeout_s``.

        Raises ``urllib.error.HTTPError`` (its body already read), ``TimeoutError`` when the
        deadline ended the try, ``OSError`` or ``http.client.HTTPException`` for transport
        errors, :class:`_Refused` for a refused redirect, :class:`MalformedAnswerError`.
        """
        s = self.settings
        req = urllib.request.Request(
            s.url,
            data=json.dumps(body).encode(),
            headers={"Content-Type": "application/json", "Accept": "application/json"},
            method="POST",
        )
        if key:  # not copied to a redirected request by urllib
            req.add_unredirected_header("Authorization", f"Bearer {key}")
        deadline = _Deadline(s.timeout_s)
        opener = urllib.request.build_opener(
            _HTTPHandler(deadline), _HTTPSHandler(deadline), _SameOriginRedirects()
        )
        try:
            with deadline:
                try:
                    with opener.open(req, timeout=s.timeout_s) as resp:
                        raw = resp.read()
                except urllib.error.HTTPError as exc:
                    exc.detail = exc.read(300)  # type: ignore[attr-defined]
                    exc.close()
                    raise
        except _Refused:
            raise
        except Exception as exc:
            if deadline.expired:
                raise TimeoutError(f"no complete answer within {s.timeout_s:g} s") from None
            if isinstance(exc, ValueError):  # urllib's "unknown url type" and the like
                raise _Refused(f"cannot send to {s.url}: {exc}") from None
            raise
        try:
            doc = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise MalformedAnswerError(f"{s.url} answered non-JSON: {raw[:200]!r}") from exc
        if not isinstance(doc, dict):
            raise MalformedAnswerError(
                f"{s.url} answered {type(doc).__name__}, not a chat-completions object"
            )
        return doc

    def _with_retries(self, what: str, call: Callable[[], Any]) -> Any:
        s = self.settings
        key = None
        for attempt in range(s.max_retries + 1):
            try:
                key = self._key()
                return call()
            except urllib.error.HTTPError as exc:
                retry = exc.code == 429 or exc.code >= 500
                raw = getattr(exc, "detail", b"")
                detail = self._scrub(raw.decode("utf-8", "replace"), key)
                err = f"HTTP {exc.code} from {s.url}: {detail}"
                if not retry:
                    raise EndpointError(
                        f"{what}: {err} (not retried; check the model name, the "
                        f"key in {s.api_key_env} and the base URL)"
                    ) from None
            except _Refused as exc:
                raise EndpointError(f"{what}: {self._scrub(str(exc), key)}") from None
            except (OSError, http.client.HTTPException) as exc:
                # TimeoutError, ConnectionError, URLError, IncompleteRead, BadStatusLine,
                # RemoteDisconnected, ...: the transport failed, the next try may not
                reason = getattr(exc, "reason", None) or exc
                text = (
                    f"{type(reason).__name__}: {reason}" if str(reason) else type(reason).__name__
                )
                err = self._scrub(f"{text} from {s.url}", key)
            except MalformedAnswerError as exc:
                err = self._scrub(str(exc), key)
                if attempt == s.max_retries:
                    raise MalformedAnswerError(
                        f"{what}: still malformed after {attempt + 1} tries from {s.url}: {err}"
                    ) from None
            if attempt == s.max_retries:
                raise EndpointError(
                    f"{what}: giving up after {attempt + 1} tries; last error: {err}"
                )
            wait = min(s.backoff_max_s, s.backoff_s * 2**attempt)
            log.warning(
                "%s: try %d/%d failed (%s); retrying in %.1f s",
                what,
                attempt + 1,
                s.max_retries + 1,
                err,
                wait,
            )
            self._sleep(wait)
        raise AssertionError("unreachable")

    def _body(self, messages: list[dict[str, str]]) -> dict[str, Any]:
        body: dict[str, Any] = {
            "model": self.settings.model,
            "messages": messages,
            "temperature": self.settings.temperature,
        }
        if self.settings.json_mode:
            body["response_format"] = {"type": "json_object"}
        return body

    def complete(self, messages: list[dict[str, str]]) -> str:
        """The content of the first choice of one chat completion (with retries)."""
        body = self._body(messages)

        def call() -> str:
            return _content(self._post(body, self._key()), self.settings.url)

        return self._with_retries(f"chat completion ({self.settings.model})", call)

    def ask_relevance(self, target: str, objects: Sequence[str]) -> frozenset[str]:
        """Which of ``objects`` the model marks relevant to ``target``; a malformed answer is
        asked again (it counts as a failed try) and raises once the retries are spent."""
        body = self._body(build_messages(target, objects))

        def call() -> frozenset[str]:
            text = _content(self._post(body, self._key()), self.settings.url)
            return parse_answer(text, target, objects)

        return self._with_retries(f"relevance of {target!r} ({self.settings.model})", call)


def _content(doc: dict[str, Any], url: str) -> str:
    try:
        content = doc["choices"][0]["message"]["content"]
    except (KeyError, IndexError, TypeError):
        raise MalformedAnswerError(
            f"{url}: answer has no choices[0].message.content: {json.dumps(doc)[:200]}"
        ) from None
    if not isinstance(content, str):
        raise MalformedAnswerError(f"{url}: choices[0].message.content is not text")
    return content


def fill_table(
    client: ChatCompletionsClient,
    path: str | Path,
    targets: Sequence[str],
    objects: Sequence[str],
    overwrite: bool = False,
    batch_size: int | None = None,
    today: str | None = None,
) -> RelevanceTable:
    """Ask the endpoint for every (target, object) pair the table at ``path`` lacks.

    A missing file starts a new table. Each target is asked about its uncovered objects (all of
    ``objects`` with ``overwrite``) in batches of ``batch_size`` (default: all at once); the table
    is written atomically after every batch, so an interrupted or failed run leaves the last
    complete table, and a rerun continues where it stopped.
    """
    path = Path(path)
    s = client.settings
    today = today or _dt.date.today().isoformat()
    if path.exists():
        table = RelevanceTable.load(path)
    else:
        table = RelevanceTable(
            (),
            {},
            {
                "produced_by": f"{s.model} via {s.base_url}",
                "date": today,
                "prompt_version": PROMPT_VERSION,
                "system_prompt": SYSTEM_PROMPT,
                "user_prompt": USER_PROMPT,
                "method": "scripts/query_relevance.py: one chat completion per target and batch of "
                "object types, JSON answers parsed by loat_graph.affinity.prompt",
                "self_relevance": "S(t, t) = 1 for every target (implicit, not listed)",
            },
            path,
        )
    prov = dict(table.provenance)
    prov["runs"] = [
        *prov.get("runs", []),
        {
            "date": today,
            "model": s.model,
            "base_url": s.base_url,
            "prompt_version": PROMPT_VERSION,
            "targets": list(targets),
        },
    ]
    table = RelevanceTable(table.objects, table.rows, prov, path)
    by = f"{s.model} via {s.base_url}"
    for target in targets:
        todo = [o for o in objects if o != target and (overwrite or not table.covers(target, o))]
        if not todo and target in table.rows:
            continue
        step = batch_size or len(todo) or 1
        batches = [todo[k : k + step] for k in range(0, len(todo), step)] or [[]]
        for i, batch in enumerate(batches):
            relevant = client.ask_relevance(target, batch) if batch else frozenset()
            table = table.with_row(target, relevant, batch, by, today)
            table.save(path)
            log.info(
                "relevance: %s: %d/%d relevant (batch %d/%d), written to %s",
                target,
                len(relevant),
                len(batch),
                i + 1,
                len(batches),
                path,
            )
    return table
