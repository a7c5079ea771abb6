<?xml version="1.0" encoding="UTF-8"?>
<!-- map_beacons.xml: map.xml with six range beacons (<balizas>, at the end), for
     the localizer's beacon runs; the tours use map.xml, which has none. The beacons
     stand 10 cm inside the wall band: at the floor's four corners (b1 sala 1,
     b2 sala 2, b3 sala 3, b4 hall) and either side of the central wall junction
     (b5 hall, b6 sala 2).
     Museum floor for guia (see README.md): 30 m x 20 m, pxcm="1" (map units are
     centimetres), 20 cm wall band. Four rooms joined by 2 m doors; exhibit cases
     are objetivos (the tour refers to their ids); three of them, standing in open
     space, are glass (vidrio="true"): the range sensors see through them. -->
<mapa id="museo_balizas" ruta="" ancho="3000" alto="2000" pxcm="1" pared="20">
  <objetivos>
    <objetivo id="abaco">
      <punto x="100" y="100"/>
      <punto x="220" y="100"/>
      <punto x="220" y="160"/>
      <punto x="100" y="160"/>
    </objetivo>
    <objetivo id="pascalina">
      <punto x="100" y="400"/>
      <punto x="220" y="400"/>
      <punto x="220" y="460"/>
      <punto x="100" y="460"/>
    </objetivo>
    <objetivo id="telar_jacquard">
      <punto x="100" y="700"/>
      <punto x="220" y="700"/>
      <punto x="220" y="820"/>
      <punto x="100" y="820"/>
    </objetivo>
    <objetivo id="maquina_diferencial" vidrio="true">
      <punto x="500" y="400"/>
      <punto x="700" y="400"/>
      <punto x="700" y="500"/>
      <punto x="500" y="500"/>
    </objetivo>
    <objetivo id="eniac">
      <punto x="1400" y="20"/>
      <punto x="1700" y="20"/>
      <punto x="1700" y="80"/>
      <punto x="1400" y="80"/>
    </objetivo>
    <objetivo id="univac">
      <punto x="2000" y="400"/>
      <punto x="2200" y="400"/>
      <punto x="2200" y="550"/>
      <punto x="2000" y="550"/>
    </objetivo>
    <objetivo id="ibm_360">
      <punto x="2860" y="200"/>
      <punto x="2980" y="200"/>
      <punto x="2980" y="400"/>
      <punto x="2860" y="400"/>
    </objetivo>
    <objetivo id="memoria_ferritas">
      <punto x="2500" y="700"/>
      <punto x="2620" y="700"/>
      <punto x="2620" y="760"/>
      <punto x="2500" y="760"/>
    </objetivo>
    <objetivo id="altair_8800" vidrio="true">
      <punto x="1500" y="1300"/>
      <punto x="1620" y="1300"/>
      <punto x="1620" y="1360"/>
      <punto x="1500" y="1360"/>
    </objetivo>
    <objetivo id="apple_ii">
      <punto x="1900" y="1300"/>
      <punto x="2020" y="1300"/>
      <punto x="2020" y="1360"/>
      <punto x="1900" y="1360"/>
    </objetivo>
    <objetivo id="zx_spectrum">
      <punto x="2300" y="1300"/>
      <punto x="2420" y="1300"/>
      <punto x="2420" y="1360"/>
      <punto x="2300" y="1360"/>
    </objetivo>
    <objetivo id="ibm_pc" vidrio="true">
      <punto x="2600" y="1700"/>
      <punto x="2720" y="1700"/>
      <punto x="2720" y="1760"/>
      <punto x="2600" y="1760"/>
    </objetivo>
    <objetivo id="fundadores">
      <punto x="800" y="1300"/>
      <punto x="920" y="1300"/>
      <punto x="920" y="1360"/>
      <punto x="800" y="1360"/>
    </objetivo>
  </objetivos>
  <obstaculos>
    <!-- muro: vestibulo / sala 1, a la izquierda de la puerta -->
    <obstaculo>
      <punto x="20" y="990"/>
      <punto x="400" y="990"/>
      <punto x="400" y="1010"/>
      <punto x="20" y="1010"/>
    </obstaculo>
    <!-- muro: vestibulo / sala 1, a la derecha de la puerta -->
    <obstaculo>
      <punto x="600" y="990"/>
      <punto x="1210" y="990"/>
      <punto x="1210" y="1010"/>
      <punto x="600" y="1010"/>
    </obstaculo>
    <!-- muro: sala 2 / sala 3, a la izquierda de la puerta -->
    <obstaculo>
      <punto x="1210" y="990"/>
      <punto x="2000" y="990"/>
      <punto x="2000" y="1010"/>
      <punto x="1210" y="1010"/>
    </obstaculo>
    <!-- muro: sala 2 / sala 3, a la derecha de la puerta -->
    <obstaculo>
      <punto x="2200" y="990"/>
      <punto x="2980" y="990"/>
      <punto x="2980" y="1010"/>
      <punto x="2200" y="1010"/>
    </obstaculo>
    <!-- muro: sala 1 / sala 2, bajo la puerta -->
    <obstaculo>
      <punto x="1190" y="20"/>
      <punto x="1210" y="20"/>
      <punto x="1210" y="300"/>
      <punto x="1190" y="300"/>
    </obstaculo>
    <!-- muro: sala 1 / sala 2, sobre la puerta -->
    <obstaculo>
      <punto x="1190" y="500"/>
      <punto x="1210" y="500"/>
      <punto x="1210" y="990"/>
      <punto x="1190" y="990"/>
    </obstaculo>
    <!-- muro: vestibulo / sala 3, bajo la puerta -->
    <obstaculo>
      <punto x="1190" y="1010"/>
      <punto x="1210" y="1010"/>
      <punto x="1210" y="1400"/>
      <punto x="1190" y="1400"/>
    </obstaculo>
    <!-- muro: vestibulo / sala 3, sobre la puerta -->
    <obstaculo>
      <punto x="1190" y="1600"/>
      <punto x="1210" y="1600"/>
      <punto x="1210" y="1980"/>
      <punto x="1190" y="1980"/>
    </obstaculo>
    <!-- mostrador de entrada -->
    <obstaculo>
      <punto x="300" y="1860"/>
      <punto x="600" y="1860"/>
      <punto x="600" y="1980"/>
      <punto x="300" y="1980"/>
    </obstaculo>
    <!-- panel informativo en L -->
    <obstaculo>
      <punto x="800" y="1700"/>
      <punto x="1000" y="1700"/>
      <punto x="1000" y="1740"/>
      <punto x="840" y="1740"/>
      <punto x="840" y="1860"/>
      <punto x="800" y="1860"/>
    </obstaculo>
  </obstaculos>
  <balizas>
    <baliza id="b1" x="30" y="30"/>
    <baliza id="b2" x="2970" y="30"/>
    <baliza id="b3" x="2970" y="1970"/>
    <baliza id="b4" x="30" y="1970"/>
    <baliza id="b5" x="1170" y="1030"/>
    <baliza id="b6" x="1230" y="970"/>
  </balizas>
</mapa>
