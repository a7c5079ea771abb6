<?xml version="1.0" encoding="UTF-8"?>
<!-- A small room for short scenario tours: 8 m x 6 m, 1 unit = 1 cm, one
     exhibit table in the middle. The battery test puts the charger at (1.2 m, 2.5 m), off the start and the route. -->
<mapa id="sala" ruta="" ancho="800" alto="600" pxcm="1" pared="20">
  <objetivos>
    <objetivo id="mesa">
      <punto x="320" y="200"/> <punto x="480" y="200"/> <punto x="480" y="290"/> <punto x="320" y="290"/>
    </objetivo>
  </objetivos>
  <obstaculos>
    <obstaculo>
      <punto x="700" y="20"/> <punto x="780" y="20"/> <punto x="780" y="90"/> <punto x="700" y="90"/>
    </obstaculo>
  </obstaculos>
</mapa>
