<?xml version="1.0" encoding="UTF-8"?>
<!-- Tour of the Fig 37 example (map units: pxcm="10", so 1000 = 1 m). -->
<guia id="recorrido1">
  <objetivo id="entrada" x="1500" y="2500" sonido="entrada" tipo="paso" tiempo_accion="0" tiempo_salida="0"/>
  <objetivo id="Vitrina1" x="5600" y="2300" sonido="vitrina1" tipo="vitrina" tiempo_accion="-2" tiempo_salida="3"/>
  <objetivo id="puerta" x="1300" y="1800" sonido="puerta" tipo="paso" tiempo_accion="0" tiempo_salida="0"/>
</guia>
