"""Small maps written inline, shared by the simulator's unit tests."""

from __future__ import annotations

import pytest
from guia_sim.mapfile import parse_map
from guia_sim.scene import StaticScene

# 10 m x 6 m (1 unit = 1 cm), 10 cm walls, one exhibit, one triangle.
ROOM_XML = """<mapa id="room" ancho="1000" alto="600" pxcm="1" pared="10">
  <objetivos>
    <objetivo id="V1">
      <punto x="400" y="250"/> <punto x="500" y="250"/>
      <punto x="500" y="350"/> <punto x="400" y="350"/>
    </objetivo>
  </objetivos>
  <obstaculos>
    <obstaculo>
      <punto x="700" y="100"/> <punto x="800" y="100"/> <punto x="750" y="200"/>
    </obstaculo>
  </obstaculos>
</mapa>
"""


@pytest.fixture
def room() -> StaticScene:
    return StaticScene(parse_map(ROOM_XML, "room.xml"))
