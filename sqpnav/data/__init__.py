"""Data files shipped with sqpnav.

``ethucy/`` holds three recorded pedestrian scenes (ETH: eth, hotel; UCY: zara1) with
their sources and citations in ``ethucy/SOURCES.md`` (see ``docs/recorded_people.md``).
"""
