"""A run's events (docs/faults.md): what was injected (faults, tramp) paired with what the
supervisor detected and did, and what it detected with nothing injected (a false alarm).

An event is ``{"kind", "leg", "time" (onset), "detected_at", "action", "cleared_at"}`` (legs
1..6, None where none applies; times [s], None where it did not happen). A fault is paired
with the first detection of its class on its leg at or after its onset (tramp and a feed
surge: the first overload after the block's entry or the surge's start), and a leg's fault
with the later detections on that leg too (a re-zeroed encoder then excluded: one event, its
actions joined); a detection paired with nothing is an event of kind ``"false_alarm"``
whose ``time`` is None.
"""

from __future__ import annotations

#: the class of detection that answers each kind of fault
CLASS = {"encoder_freeze": "encoder", "encoder_dropout": "encoder", "encoder_step": "encoder",
         "encoder_drift": "encoder", "force_loss": "leg", "force_stuck": "leg",
         "force_limited": "leg", "sensor_fail": "leg", "feed_surge": "overload",
         "tramp": "overload"}


def events(faults: list[dict], tramp, detections: list[dict]) -> list[dict]:
    """The events of a run (module docstring): ``faults`` the checked fault list, ``tramp``
    the :class:`~crusher_pin.loads.tramp.TrampLoad` or None, ``detections`` the
    supervisor's."""
    injected = [dict(f) for f in faults]
    if tramp is not None:
        injected += [{"kind": "tramp", "time": b.time, "size": b.size, "angle": b.angle,
                      "first_contact": b.touched, "left": b.left, "peak_force_n": b.peak}
                     for b in tramp.blocks]
    injected.sort(key=lambda f: f["time"])
    used, out = set(), []
    for f in injected:
        cls = CLASS[f["kind"]]
        match = next((k for k, d in enumerate(detections) if k not in used
                      and d["class"] == cls and d["detected_at"] >= f["time"]
                      and (cls == "overload" or d["leg"] == f.get("leg"))), None)
        d = detections[match] if match is not None else {}
        actions = []
        if match is not None:  # and the later detections of the same class and leg: its own
            for k, x in enumerate(detections):
                if k not in used and k >= match and x["class"] == cls and (
                        cls == "overload" and k == match or cls != "overload"
                        and x["leg"] == f.get("leg")):
                    used.add(k)
                    actions.append(x["action"])
        out.append({**f, "leg": f.get("leg"), "detected_at": d.get("detected_at"),
                    "action": "; then ".join(actions) or None,
                    "cleared_at": d.get("cleared_at")})
    for k, d in enumerate(detections):
        if k not in used:
            out.append({"kind": "false_alarm", "class": d["class"], "leg": d["leg"],
                        "time": None, "detected_at": d["detected_at"], "action": d["action"],
                        "cleared_at": d["cleared_at"]})
    return out


def describe(e: dict) -> str:
    """One event in words: what, on which leg, when, and what the supervisor did."""
    leg = "" if e.get("leg") is None else f" leg {e['leg']}"
    when = "" if e.get("time") is None else f" at {e['time']:.4g} s"
    extra = ""
    if e["kind"] == "tramp":
        extra = (f" (a {1e3 * e['size']:.3g} mm block; first contact "
                 + ("none" if e["first_contact"] is None else f"{e['first_contact']:.4g} s")
                 + f", peak {e['peak_force_n'] / 1e3:.3g} kN, "
                 + ("still in" if e["left"] is None else f"left at {e['left']:.4g} s") + ")")
    seen = ("not detected" if e.get("detected_at") is None else
            f"detected at {e['detected_at']:.4g} s: {e['action']}")
    cleared = "" if e.get("cleared_at") is None else f", cleared at {e['cleared_at']:.4g} s"
    what = e["kind"] if e["kind"] != "false_alarm" else f"FALSE ALARM ({e['class']})"
    return f"{what}{leg}{when}{extra}; {seen}{cleared}"
