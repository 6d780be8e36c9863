"""Server errors in words a Blender user understands (never a traceback)."""

# Where a JSON pointer of the exported scene points, in the user's terms.
_PLACES = (
    ("/shapes/0/file", "the exported scene"),
    ("/shapes", "the exported geometry"),
    ("/camera", "the active camera"),
    ("/film", "the render resolution"),
    ("/render", "the Lucent render settings"),
    ("/lights", "the world"),
    ("/materials", "the materials"),
    ("/assets", "the uploaded files"),
)


def _place(pointer):
    for prefix, words in _PLACES:
        if pointer == prefix or pointer.startswith(prefix + "/") or prefix.startswith(pointer + "/"):
            return words
    return "the scene"


def _seconds(value):
    if value is None:
        return "a moment"
    return f"{value:.0f} s" if value >= 1 else "a second"


def describe(error, server):
    """One sentence (or two) for a client error: a LucentError, ServerUnreachable, AssetError or OSError."""
    status = getattr(error, "status", None)
    code = getattr(error, "code", None)
    message = (getattr(error, "message", None) or str(error)).strip().rstrip(".")
    pointer = getattr(error, "pointer", None)
    if code == "unreachable":
        return (f"Cannot reach the Lucent server at {server} ({getattr(error, 'reason', message)}). Is lucentd "
                "running there? The server is set in Preferences > Add-ons > Lucent Render, or by LUCENT_SERVER")
    if status is None:  # AssetError, OSError: a local file problem
        return f"A file of the exported scene cannot be sent: {message}"
    if status == 401:
        return "The Lucent server needs a token: set the token in Preferences > Add-ons > Lucent Render"
    if status == 403:
        return f"The Lucent server refused the request: {message}"
    if status == 422:
        where = f" (in {_place(pointer)}, at {pointer})" if pointer else ""
        return f"Lucent cannot render this scene: {message}{where}"
    if status == 424:
        names = ", ".join(error.missing[:5]) + (" ..." if len(error.missing) > 5 else "")
        return (f"The server is missing {len(error.missing) or 'some'} uploaded file(s) of this scene ({names}); "
                "it may have cleaned its store since they were sent. Render again to send them again")
    if status == 413:
        where = f" ({_place(pointer)}, at {pointer})" if pointer else ""
        return f"The scene is over the Lucent server's limits: {message}{where}"
    if status == 429:
        return (f"The Lucent server is limiting how often jobs are submitted; try again in "
                f"{_seconds(error.retry_after)}")
    if status == 503:
        return f"The Lucent server is busy ({message}); try again in {_seconds(error.retry_after)}"
    if status == 507:
        return "The Lucent server's file store is full; ask its operator to make room, then render again"
    if status == 404:
        return (f"The Lucent server at {server} does not offer this ({message}): it may be an older lucentd, "
                "without the file uploads this add-on needs")
    if status >= 500:
        return f"The Lucent server failed ({status} {code}: {message})"
    return f"The Lucent server refused the job ({status} {code}: {message})"
