<?xml version="1.0" encoding="UTF-8" ?>
<!-- The seed's own demo map (chapter 3, Fig 12): a 6 m x 2 m corridor with one
     4.4 m x 1 m table in the middle, leaving 50 cm gaps above and below it. -->
<mapa alto="2000" ancho="6000" id="planta3" pared="0"
pxcm="10" ruta="">
  <objetivos />
  <obstaculos>
  <obstaculo>
  <punto x="800" y="500" />
  <punto x="5200" y="500" />
  <punto x="5200" y="1500" />
  <punto x="800" y="1500" />
  </obstaculo>
  </obstaculos>
  </mapa>
