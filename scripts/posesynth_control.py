#!/usr/bin/env python3
"""A small client for PoseSynth's control API (docs/control-api.md). Standard library only;
copy it next to your trial script.

As a library:
    from posesynth_control import Control
    with Control(port=7300, token_file="token.txt") as ps:
        ps.call("weights.set", converter="mix", weights={"userA": 0.5, "userB": 0.5})
        ps.call("event", label="trial 1 start", payload={"condition": "synchronous"})

From the shell:
    scripts/posesynth_control.py --port 7300 --token-file token.txt converters.list
    scripts/posesynth_control.py --port 7300 --token-file token.txt weights.set \
        '{"converter": "mix", "weights": {"userA": 0.2, "userB": 0.8}, "at_frame": 900}'
    scripts/posesynth_control.py --port 7300 --token-file token.txt --listen frame bind_lost
"""
import argparse
import json
import socket
import sys
import time

WRONG_TOKEN = -32001
TOO_MANY_WRONG_TOKENS = -32005


class ControlError(Exception):
    """A JSON-RPC error answer: .code and .message."""

    def __init__(self, code, message):
        super().__init__(f"{message} (code {code})")
        self.code = code
        self.message = message


def read_token(token_file):
    """The token: the first line of the file. Raises ValueError naming the file when it is empty
    and OSError when it cannot be read."""
    with open(token_file, encoding="utf-8") as f:
        token = f.readline().strip()
    if not token:
        raise ValueError(f"{token_file}: the first line (the token) is empty")
    return token


class Control:
    def __init__(self, host="127.0.0.1", port=7300, token=None, token_file=None, timeout=5.0):
        if token is None and token_file is not None:
            token = read_token(token_file)
        self._sock = socket.create_connection((host, port), timeout=timeout)
        self._file = self._sock.makefile("rwb")
        self._next_id = 1
        self.notifications = []  # notifications that arrived while waiting for an answer
        if token is not None:
            self._auth(token)

    def _auth(self, token):
        # After a few wrong tokens (anyone's) the server checks one a second: wait and try again.
        for attempt in range(5):
            try:
                return self.call("auth", token=token)
            except ControlError as e:
                if e.code != TOO_MANY_WRONG_TOKENS or attempt == 4:
                    self.close()
                    raise
                time.sleep(1.0)

    def close(self):
        self._file.close()
        self._sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def call(self, method, **params):
        """Sends one request and returns its result; raises ControlError on an error answer."""
        request_id = self._next_id
        self._next_id += 1
        message = {"jsonrpc": "2.0", "id": request_id, "method": method, "params": params}
        self._file.write((json.dumps(message) + "\n").encode())
        self._file.flush()
        while True:
            answer = self._read()
            if "method" in answer and "id" not in answer:
                self.notifications.append(answer)
                continue
            if answer.get("id") != request_id:
                continue
            if "error" in answer:
                raise ControlError(answer["error"]["code"], answer["error"]["message"])
            return answer["result"]

    def next_notification(self):
        """Blocks until the server sends a notification (after a `subscribe` call)."""
        if self.notifications:
            return self.notifications.pop(0)
        while True:
            answer = self._read()
            if "method" in answer and "id" not in answer:
                return answer

    def _read(self):
        line = self._file.readline()
        if not line:
            raise ConnectionError("the PoseSynth session closed the connection")
        return json.loads(line)


def main():
    parser = argparse.ArgumentParser(description="Call PoseSynth's control API.")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=7300)
    parser.add_argument("--token-file", required=True)
    parser.add_argument("--listen", nargs="*", metavar="EVENT",
                        help="subscribe to these notifications (default all) and print them until Ctrl-C")
    parser.add_argument("method", nargs="?", help="e.g. converters.list, weights.set, event")
    parser.add_argument("params", nargs="?", default="{}", help="the parameters as a JSON object")
    args = parser.parse_args()
    try:
        params = json.loads(args.params)
    except json.JSONDecodeError as e:
        return fail(f"the parameters are not a JSON object: {e}", 2)
    if not isinstance(params, dict):
        return fail("the parameters must be a JSON object, e.g. '{\"converter\": \"mix\"}'", 2)
    try:
        token = read_token(args.token_file)
    except (OSError, ValueError) as e:
        return fail(f"token file: {describe(e)}", 2)
    try:
        with Control(args.host, args.port, token=token, timeout=None) as ps:
            if args.method:
                print(json.dumps(ps.call(args.method, **params), indent=2))
            if args.listen is not None:
                events = {"events": args.listen} if args.listen else {}
                ps.call("subscribe", **events)
                while True:
                    print(json.dumps(ps.next_notification()), flush=True)
    except ControlError as e:
        if e.code == WRONG_TOKEN and e.message.endswith("wrong token"):
            return fail(f"the session refused the token from {args.token_file} (wrong token)", 1)
        return fail(str(e), 1)
    except OSError as e:  # no session on that port, or it closed the connection
        return fail(f"{args.host}:{args.port}: {describe(e)}", 1)
    except KeyboardInterrupt:
        return 0
    return 0


def describe(e):
    if isinstance(e, OSError) and e.strerror:
        return e.strerror + (f": {e.filename}" if e.filename else "")
    return str(e) or type(e).__name__


def fail(message, code):
    print(f"error: {message}", file=sys.stderr)
    return code

if __name__ == "__main__":
    sys.exit(main())
