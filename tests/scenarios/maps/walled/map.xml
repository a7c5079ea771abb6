<?xml version="1.0" encoding="UTF-8"?>
<!-- The room with one exhibit walled in: a closed box of four walls around
     the goal "encerrada" (650, 400); no path reaches it at any safety distance. -->
<mapa id="sala_tapiada" ruta="" ancho="800" alto="500" pxcm="1" pared="20">
  <objetivos>
    <objetivo id="mesa">
      <punto x="320" y="200"/> <punto x="480" y="200"/> <punto x="480" y="290"/> <punto x="320" y="290"/>
    </objetivo>
  </objetivos>
  <obstaculos>
    <obstaculo> <punto x="580" y="330"/> <punto x="720" y="330"/> <punto x="720" y="345"/> <punto x="580" y="345"/> </obstaculo>
    <obstaculo> <punto x="580" y="455"/> <punto x="720" y="455"/> <punto x="720" y="470"/> <punto x="580" y="470"/> </obstaculo>
    <obstaculo> <punto x="580" y="345"/> <punto x="595" y="345"/> <punto x="595" y="455"/> <punto x="580" y="455"/> </obstaculo>
    <obstaculo> <punto x="705" y="345"/> <punto x="720" y="345"/> <punto x="720" y="455"/> <punto x="705" y="455"/> </obstaculo>
  </obstaculos>
</mapa>
