<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE mapa SYSTEM "mapa.dtd">
<mapa id="mapaEjemplo" ruta="" ancho="8000" alto="5000" pxcm="10" pared="20">
<objetivos>
<objetivo id="Vitrina1">
<punto x="5150" y="1070"/>
<punto x="6200" y="1110"/>
<punto x="6140" y="1420"/>
<punto x="5440" y="1410"/>
</objetivo>
<objetivo id="puerta">
<punto x="450" y="1440"/>
<punto x="430" y="1460"/>
<punto x="380" y="2080"/>
<punto x="90" y="2100"/>
</objetivo>
</objetivos>

<obstaculos>
<obstaculo>
<punto x="540" y="20"/>
<punto x="3140" y="60"/>
<punto x="3120" y="660"/>
<punto x="630" y="510"/>
</obstaculo>
<obstaculo>
<punto x="4980" y="20"/>
<punto x="6680" y="50"/>
<punto x="6380" y="620"/>
<punto x="5100" y="770"/>
</obstaculo>
<obstaculo>
<punto x="710" y="4370"/>
<punto x="3220" y="4320"/>
<punto x="3190" y="4980"/>
<punto x="810" y="4970"/>
</obstaculo>
<obstaculo>
<punto x="5060" y="4280"/>
<punto x="7060" y="4250"/>
<punto x="7000" y="4980"/>
<punto x="5350" y="4930"/>
</obstaculo>
</mapa>
