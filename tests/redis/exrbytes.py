"""EXR bytes comparable across runs: the header's date blanked (OIIO stamps the encoding time), so that
equal bytes mean equal pixels and equal every other header field."""


def blank_date(body):
    for tag in (b"capDate\x00string\x00", b"DateTime\x00string\x00"):  # OpenEXR's name, OIIO's name
        at = body.find(tag)
        if at >= 0:
            start = at + len(tag) + 4
            size = int.from_bytes(body[at + len(tag):start], "little")
            body = body[:start] + b"\x00" * size + body[start + size:]
    return body
