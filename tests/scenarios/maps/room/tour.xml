<?xml version="1.0" encoding="UTF-8"?>
<!-- A short tour of the room: entrance (the charger), round the table, back. -->
<guia id="sala">
  <objetivo id="entrada" x="120" y="120" sonido="bienvenida" tipo="paso" tiempo_accion="0" tiempo_salida="0"/>
  <objetivo id="este" x="640" y="250" sonido="vitrina1" tipo="vitrina" tiempo_accion="-2" tiempo_salida="1"/>
  <objetivo id="norte" x="400" y="460" sonido="vitrina2" tipo="vitrina" tiempo_accion="1" tiempo_salida="0"/>
  <objetivo id="oeste" x="150" y="420" sonido="despedida" tipo="paso" tiempo_accion="0" tiempo_salida="0"/>
</guia>
