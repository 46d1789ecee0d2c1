"""A client of the console's HTTP API for Python scripts (standard library only)::

    from sylva.console.client import ConsoleClient
    c = ConsoleClient("http://127.0.0.1:8080/")          # or the URL with ?token=...
    c.put("/api/harvest", {"trees": [{"id": "d12"}]})
    c.post("/api/mission/start", {})
    c.wait_mission(lambda m: m["phase"] in ("finished", "failed"))

Errors come back as ConsoleError with the HTTP status and the server's message.
"""
import json
import time
import urllib.error
import urllib.parse
import urllib.request


class ConsoleError(RuntimeError):
    """An error answer (HTTP 4xx or 5xx) of the console: `status` is the HTTP status code
    (int), `message` the server's error message (the ``error`` field of its JSON answer, or
    the answer's text)."""
    def __init__(self, status, message):
        super().__init__("HTTP {}: {}".format(status, message))
        self.status = status
        self.message = message


class ConsoleClient:
    """A client of one console server.

    `url` is the console's address as ``sylva console`` prints it
    (``http://HOST:PORT/``, with ``?token=...`` off loopback: the token is taken from it);
    `token` gives the access token instead; `timeout_s` is the time one request may take
    (s). Requests carry the token as ``Authorization: Bearer TOKEN``."""
    def __init__(self, url, token=None, timeout_s=30.0):
        parts = urllib.parse.urlsplit(url)
        query = urllib.parse.parse_qs(parts.query)
        self.token = token or (query.get("token") or [None])[0]
        self.base = "{}://{}".format(parts.scheme, parts.netloc)
        self.timeout_s = timeout_s

    def request(self, method, path, body=None, raw=False):
        """(status, parsed JSON or text) of one request; ConsoleError for a 4xx/5xx answer."""
        data = None
        headers = {}
        if self.token:
            headers["Authorization"] = "Bearer " + self.token
        if body is not None:
            data = body if raw else json.dumps(body).encode()
            headers["Content-Type"] = "text/plain" if raw else "application/json"
        req = urllib.request.Request(self.base + path, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=self.timeout_s) as r:
                return r.status, _decode(r)
        except urllib.error.HTTPError as e:
            payload = _decode(e)
            raise ConsoleError(e.code, payload.get("error", payload) if isinstance(payload, dict) else payload)

    def get(self, path):
        """GET `path` (e.g. ``/api/state``): the parsed JSON answer (or its text); ConsoleError
        for an error answer, urllib.error.URLError (an OSError) when the server cannot be reached."""
        return self.request("GET", path)[1]

    def post(self, path, body=None):
        """POST `body` (a JSON-serialisable object; None: ``{}``) to `path`: the parsed answer;
        ConsoleError for an error answer."""
        return self.request("POST", path, {} if body is None else body)[1]

    def put(self, path, body):
        """PUT `body` (a JSON-serialisable object) to `path`: the parsed answer; ConsoleError for an
        error answer."""
        return self.request("PUT", path, body)[1]

    def delete(self, path):
        """DELETE `path` (e.g. ``/api/harvest/d12``): the parsed answer; ConsoleError for an error
        answer."""
        return self.request("DELETE", path)[1]

    def wait_mission(self, done, timeout_s=600.0, period_s=0.5):
        """Polls /api/mission/state until done(state) is true; returns the whole /api/mission
        snapshot then."""
        t_end = time.monotonic() + timeout_s
        while True:
            m = self.get("/api/mission/state")
            if done(m):
                return self.get("/api/mission")
            if time.monotonic() > t_end:
                raise TimeoutError("the mission did not reach the expected state in {} s (phase {})".format(
                    timeout_s, m["phase"]))
            time.sleep(period_s)


def _decode(r):
    text = r.read().decode("utf-8", "replace")
    if "json" in (r.headers.get("Content-Type") or ""):
        try:
            return json.loads(text)
        except ValueError:
            return text
    return text
