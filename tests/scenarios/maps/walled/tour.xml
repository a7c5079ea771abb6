<?xml version="1.0" encoding="UTF-8"?>
<guia id="tapiada">
  <objetivo id="entrada" x="100" y="100" sonido="bienvenida" tipo="paso" tiempo_accion="0" tiempo_salida="0"/>
  <objetivo id="este" x="640" y="150" sonido="vitrina1" tipo="vitrina" tiempo_accion="0" tiempo_salida="0"/>
  <objetivo id="encerrada" x="650" y="400" sonido="vitrina2" tipo="vitrina" tiempo_accion="0" tiempo_salida="0"/>
  <objetivo id="oeste" x="150" y="380" sonido="despedida" tipo="paso" tiempo_accion="0" tiempo_salida="0"/>
</guia>
