<?xml version="1.0" encoding="UTF-8"?>
<!-- The museum tour: goals in visiting order; positions in map units (cm);
     sonido ids are the goal ids (maps/museo/sounds.xml maps them to files). -->
<guia id="recorrido_museo">
  <objetivo id="bienvenida" x="250" y="1500" sonido="bienvenida" tipo="paso" tiempo_accion="0" tiempo_salida="2"/>
  <objetivo id="fundadores" x="860" y="1200" sonido="fundadores" tipo="vitrina" tiempo_accion="0" tiempo_salida="3"/>
  <objetivo id="abaco" x="160" y="260" sonido="abaco" tipo="vitrina" tiempo_accion="-2" tiempo_salida="3"/>
  <objetivo id="maquina_diferencial" x="600" y="300" sonido="maquina_diferencial" tipo="vitrina" tiempo_accion="0" tiempo_salida="3"/>
  <objetivo id="eniac" x="1550" y="180" sonido="eniac" tipo="vitrina" tiempo_accion="-2" tiempo_salida="3"/>
  <objetivo id="univac" x="2100" y="300" sonido="univac" tipo="vitrina" tiempo_accion="0" tiempo_salida="3"/>
  <objetivo id="memoria_ferritas" x="2560" y="600" sonido="memoria_ferritas" tipo="vitrina" tiempo_accion="0" tiempo_salida="3"/>
  <objetivo id="apple_ii" x="1960" y="1200" sonido="apple_ii" tipo="vitrina" tiempo_accion="-2" tiempo_salida="3"/>
  <objetivo id="zx_spectrum" x="2360" y="1200" sonido="zx_spectrum" tipo="vitrina" tiempo_accion="0" tiempo_salida="3"/>
  <objetivo id="despedida" x="400" y="1300" sonido="despedida" tipo="paso" tiempo_accion="0" tiempo_salida="0"/>
</guia>
