<?xml version="1.0" encoding="UTF-8"?>
<!-- The seed's chapter 6 demo on planta3: from the left end of the corridor to the
     right end and back, through a 50 cm gap beside the table (map units:
     pxcm="10", so 1000 = 1 m). Only reachable with a reduced safety distance. -->
<guia id="demo_planta3">
  <objetivo id="izquierda" x="400" y="1000" sonido="izquierda" tipo="paso" tiempo_accion="0" tiempo_salida="1"/>
  <objetivo id="derecha" x="5600" y="1000" sonido="derecha" tipo="paso" tiempo_accion="0" tiempo_salida="1"/>
  <objetivo id="vuelta" x="400" y="1000" sonido="vuelta" tipo="paso" tiempo_accion="0" tiempo_salida="0"/>
</guia>
