#!/usr/bin/env python3
"""Submission rate limit of a real lucentd (issue 16): a burst past the token bucket gets 429 with
Retry-After and the JSON error envelope, other clients are unaffected, a client that waits Retry-After
seconds is admitted again, and /metrics counts the refusals. Per address without a token, per token
with --token-file. Malformed --rate-limit values exit 2.

Usage: rate_limit_test.py LUCENTD     (loopback only; bounded: ~60 requests, ~10 s on a quiet machine)
"""
import json
import os
import re
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from lucentd_proc import TINY_SCENE, Lucentd, free_port  # noqa: E402

LUCENTD = sys.argv[1]
TOKEN = "rate-test-token-0123456789"


class Server(Lucentd):
    def __init__(self, data, *flags):
        super().__init__(LUCENTD, data, *flags)


def check_429(status, body, retry):
    assert status == 429, (status, body)
    err = json.loads(body)["error"]
    assert err["code"] == "rate_limited" and err["message"], err
    assert retry is not None and retry.isdigit() and 1 <= int(retry) <= 2, retry  # 1 token at 0.5/s: <= 2 s
    return int(retry)


def burst(srv, n, **kw):
    return [srv.request("POST", "/v1/jobs", TINY_SCENE, **kw) for _ in range(n)]


with tempfile.TemporaryDirectory() as tmp:
    for bad in ("fast", "0/s", "2/s,0", "nan/s"):
        r = subprocess.run([LUCENTD, "--port", str(free_port()), "--data", tmp, "--rate-limit", bad],
                           capture_output=True, text=True, timeout=20)
        assert r.returncode == 2 and "--rate-limit" in r.stderr, (bad, r.returncode, r.stderr)

    # Per address: 0.5/s, burst 5. 20 back-to-back submissions: 5 pass (+1 per 2 s the burst takes).
    srv = Server(os.path.join(tmp, "a"), "--rate-limit", "0.5/s,5")
    try:
        t = time.monotonic()
        answers = burst(srv, 20)
        # /v1/validate renders on an HTTP thread: it is a submission too, and shares the bucket.
        validates = [srv.request("POST", "/v1/validate", TINY_SCENE) for _ in range(3)]
        took = time.monotonic() - t
        ok = [a for a in answers if a[0] == 202]
        limited = [a for a in answers if a[0] != 202]
        allowed = 5 + int(took * 0.5)
        print(f"per address: {len(ok)} of 20 admitted in {took:.2f} s (bucket allows {allowed}), "
              f"{len(limited)} refused")
        assert 5 <= len(ok) <= allowed, (len(ok), allowed)
        assert all(a[0] == 202 for a in answers[:5]), [a[0] for a in answers]
        waits = [check_429(*a) for a in limited]
        # Reads are not submissions; another address has its own bucket.
        assert srv.request("GET", "/v1/jobs")[0] == 200
        assert srv.request("GET", "/healthz")[0] == 200
        other = burst(srv, 5, source="127.0.0.2")
        assert all(a[0] == 202 for a in other), [a[0] for a in other]
        limited += [v for v in validates if v[0] == 429]
        assert len(limited) - len(waits) >= 3 - (allowed - len(ok)), [v[0] for v in validates]
        waits += [check_429(*v) for v in validates if v[0] == 429]
        # After Retry-After seconds a token is back.
        time.sleep(max(waits))
        status, body, _ = srv.request("POST", "/v1/jobs", TINY_SCENE)
        assert status == 202, (status, body)
        status, body, _ = srv.request("GET", "/metrics")
        refused = float(re.search(r"^lucent_http_rate_limited_total (\S+)$", body.decode(), re.M).group(1))
        print(f"per address: lucent_http_rate_limited_total {refused:.0f}")
        assert refused == len(limited), (refused, len(limited))
    finally:
        srv.stop()

    # Per token: two addresses presenting the one token share its bucket.
    token_file = os.path.join(tmp, "token")
    with open(token_file, "w") as f:
        f.write(TOKEN + "\n")
    srv = Server(os.path.join(tmp, "b"), "--rate-limit", "0.5/s,4", "--token-file", token_file)
    try:
        # Unauthenticated requests are refused (401) before the limiter and take no token.
        assert all(a[0] == 401 for a in burst(srv, 6)), "401 first"
        t = time.monotonic()
        first = burst(srv, 4, token=TOKEN)
        second = burst(srv, 4, source="127.0.0.2", token=TOKEN)
        took = time.monotonic() - t
        assert all(a[0] == 202 for a in first), [a[0] for a in first]
        refused = [a for a in second if a[0] == 429]
        print(f"per token: 4 admitted from 127.0.0.1, then {4 - len(refused)} of 4 from 127.0.0.2 "
              f"in {took:.2f} s")
        assert len(refused) >= max(1, 3 - int(took * 0.5)), [a[0] for a in second]
        for a in refused:
            check_429(*a)
    finally:
        srv.stop()
print("rate_limit_test: ok")
