"""The dates of Vector ASC headers, read the same on every machine and in every locale.

CANoe and CANalyzer write the ``date`` line and each ``Begin Triggerblock`` in the logging
PC's locale and clock format::

    date Tue Jul 14 02:30:05.250 pm 2026        English, 12 h, milliseconds
    date Tue Jul 14 14:30:05 2026               English, 24 h, no milliseconds
    date Di Jul 14 14:30:05.250 2026            German day name
    date Mi Mrz 4 09:05:00.000 2026             German Windows' short month names
    date Do Okt 8 08:15:30.5 vorm. 2026         German am/pm markers

The weekday is ignored (the date fixes it); month names are English or German (``Mär``,
``Mrz``, ``Mai``, ``Okt``, ``Dez``, also ``Sept``, ``Maerz``), any case; ``am``/``pm``
(``a.m.``, ``vorm.``/``nachm.``) select the 12 h clock. python-can's parser knows fewer
month names, depends on this machine's ``%p`` locale and reads the result in this machine's
time zone; this one returns the wall clock as written, without a zone.
"""

from __future__ import annotations

import datetime as dt
import re

MONTHS = {"jan": 1, "feb": 2, "mar": 3, "mär": 3, "mrz": 3, "maerz": 3, "märz": 3,
          "apr": 4, "may": 5, "mai": 5, "jun": 6, "jul": 7, "aug": 8, "sep": 9, "sept": 9,
          "oct": 10, "okt": 10, "nov": 11, "dec": 12, "dez": 12}

_DATE = re.compile(
    r"^(?:(?P<wd>[^\W\d_]+)\.?,?\s+)?(?P<mon>[^\W\d_]+)\.?\s+(?P<day>\d{1,2})\.?,?\s+"
    r"(?P<h>\d{1,2}):(?P<m>\d{2}):(?P<s>\d{2})(?:[.,](?P<f>\d{1,6}))?"
    r"(?:\s*(?P<ap>am|pm|a\.m\.|p\.m\.|vorm\.?|nachm\.?))?\s+(?P<y>\d{4})$",
    re.IGNORECASE)

#: what a date should look like, for messages
EXPECTED = "'<weekday> <month> <day> <hh:mm:ss[.mmm]> [am|pm] <year>'"


def parse_asc_date(text: str) -> dt.datetime | None:
    """The naive wall-clock datetime of an ASC header date, None when it is not one.

    Parameters
    ----------
    text : str
        What follows ``date`` or ``Begin Triggerblock`` (the weekday may be absent).
    """
    m = _DATE.match(text.strip())
    if not m:
        return None
    month = MONTHS.get(m.group("mon").lower())
    if month is None:
        return None
    hour = int(m.group("h"))
    ap = (m.group("ap") or "").lower()
    if ap:
        if not 1 <= hour <= 12:
            return None
        pm = ap.startswith(("p", "n"))
        hour = hour % 12 + (12 if pm else 0)
    frac = m.group("f") or ""
    try:
        return dt.datetime(int(m.group("y")), month, int(m.group("day")), hour,
                           int(m.group("m")), int(m.group("s")),
                           int(frac.ljust(6, "0")) if frac else 0)
    except ValueError:
        return None
