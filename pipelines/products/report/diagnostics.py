"""The report's J1939 diagnostics: DM1 active fault codes and transport-protocol losses,
drawn from the ingest report's ``j1939`` part
(:class:`~pipelines.recordings.ingest.IngestReport`)."""

from __future__ import annotations

from typing import Any

from pipelines.products.report import html as H

#: lamp keys of a DM1 fault (ingest report) and their words
LAMP_WORDS = (("lamp_mil", "MIL"), ("lamp_red_stop", "red stop"),
              ("lamp_amber_warning", "amber warning"), ("lamp_protect", "protect"))


def j1939_html(j: dict[str, Any]) -> str:
    """HTML of the DM1 faults and transport sessions ("" when the recording had none)."""
    if not j:
        return ""
    body = ""
    faults = j.get("dm1", [])
    if faults:
        rows = [[f"0x{f['source_address']:02X}", f["spn"], f["fmi"], f["occurrence_count"],
                 f["conversion_method"], H.Raw(f"{f['first_s']:.3f}–{f['last_s']:.3f}"),
                 ", ".join(w for k, w in LAMP_WORDS if f.get(k) == "on") or "none",
                 "yes" if f["active_at_end"] else "no"] for f in faults]
        body += ("<h3>J1939 DM1 active fault codes</h3>"
                 + H.table(["sender", "SPN", "FMI", "OC", "CM", "seen (s)", "lamps on",
                            "active at end"], rows))
    tp = j.get("transport", {})
    if tp.get("sessions"):
        lost = sum(1 for p in tp.get("problems", []) if not p["delivered"])
        body += (f'<p class="meta">J1939 transport protocol: {tp["sessions"]} session(s) '
                 f'({tp["bam"]} BAM, {tp["rts_cts"]} RTS/CTS), {tp["delivered"]} message(s) '
                 f"reassembled, {tp['problem_count']} problem(s), {lost} message(s) lost.</p>")
    return body
