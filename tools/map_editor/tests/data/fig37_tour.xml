<?xml version="1.0" encoding="UTF-8"?>
<guia id="recorrido1">
  <objetivo id="entrada" x="1000" y="2500" sonido="bienvenida" tipo="paso" tiempo_accion="0" tiempo_salida="0"/>
  <objetivo id="Vitrina1" x="5600" y="1900" sonido="vitrina1" tipo="vitrina" tiempo_accion="-2" tiempo_salida="3"/>
  <objetivo id="salida" x="7500" y="2500" sonido="despedida" tipo="paso" tiempo_accion="0" tiempo_salida="0"/>
</guia>
